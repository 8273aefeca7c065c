"""Grading a class: submissions (:mod:`.manifest`), built once (:mod:`.build`,
:mod:`.catkin`), played as jobs (:mod:`.jobs`), scored by a rule (:mod:`.rubric`) and
ranked (:mod:`.grader`) on the leaderboard (:mod:`.leaderboard`)."""
