"""The OS-level sandbox for user code (issue #23): its namespaces, its view of the files,
its seccomp filter and limits, that nothing it starts outlives it, and the attacks of the
issue, played by the hostile controllers of ``benchmarks/hostile.py``.

The hostile controllers are loaded from a copy of ``benchmarks/hostile.py`` written to
``tmp_path`` with what they aim at (``PROBE``). These tests need bubblewrap: they skip
without it, and fail instead under ``TURTLESCOUT_REQUIRE_SANDBOX=1`` (as in CI).
"""

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

import turtlescout
from turtlescout import sandbox
from turtlescout.errors import InputError
from turtlescout.robot.controllers.isolated import IsolatedController, module_paths
from turtlescout.sandbox import Limits, spawn, stop

HOSTILE = Path(__file__).parents[1] / "benchmarks" / "hostile.py"
REQUIRE_VAR = "TURTLESCOUT_REQUIRE_SANDBOX"
GRANDCHILD = "ts-hostile-gc"  # hostile.GRANDCHILD_NAME


@pytest.fixture
def hostile(tmp_path, monkeypatch, contained):
    """``hostile(Class, **probe)``: an IsolatedController of that hostile controller,
    sandboxed (``sandbox=``, ``limits=`` and ``step_timeout_s=`` go to it)."""
    folder = tmp_path / "hostile"
    folder.mkdir()
    monkeypatch.syspath_prepend(str(folder))

    def make(name, sandbox_mode="require", step_timeout_s=5.0, limits=None, **probe):
        module = f"hostile_{name.lower()}"
        (folder / f"{module}.py").write_text(
            HOSTILE.read_text() + f"\nPROBE.update({probe!r})\n")
        return IsolatedController(f"{module}:{name}", step_timeout_s=step_timeout_s,
                                  sandbox=sandbox_mode, limits=limits)

    return make


def play_it(controller, out=None, seconds=3.0):
    from turtlescout import play

    return play(1, controller, "odometry", time_limit_s=seconds, odometry_noise="none",
                out=out)


def inside(code: str, **kwargs) -> dict:
    """Run ``code`` in the sandbox; the JSON it prints last."""
    proc = spawn([sys.executable, "-c", code], mode="require", stdout=subprocess.PIPE,
                 **kwargs)
    try:
        out, _ = proc.communicate(timeout=60)
    finally:
        stop(proc)
    assert proc.returncode == 0, out
    return json.loads(out.splitlines()[-1])


def survivors(name: str) -> list[int]:
    """Processes whose name (``/proc/PID/comm``) is ``name``."""
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                if Path(f"/proc/{entry}/comm").read_text().strip() == name:
                    found.append(int(entry))
            except OSError:
                pass
    return found


# -- the modes ------------------------------------------------------------------------------


def test_an_unknown_mode_is_one_line():
    assert sandbox.SANDBOX_MODES == ("auto", "require", "off")
    with pytest.raises(InputError, match=r"^sandbox: unknown mode 'strict' \(known: auto, "
                                         r"require, off\)$"):
        sandbox.check_sandbox("strict")
    assert sandbox.check_sandbox("off") is False


def test_without_bubblewrap_auto_warns_once_and_plays_and_require_refuses(monkeypatch,
                                                                         capsys):
    monkeypatch.setattr(sandbox.bwrap, "unusable_reason", lambda: "bubblewrap not found")
    monkeypatch.setattr(sandbox, "_warned", set())
    assert sandbox.check_sandbox("auto") is False
    proc = spawn([sys.executable, "-c", "print('played')"], stdout=subprocess.PIPE)
    assert proc.communicate(timeout=60)[0] == b"played\n"
    assert not sandbox.is_contained(proc) and stop(proc) == 0
    assert capsys.readouterr().err.splitlines() == [
        "turtlescout: warning: user code is not contained (bubblewrap not found); "
        "--sandbox require makes this an error"]
    with pytest.raises(InputError) as err:
        IsolatedController("sample_controllers:ChecksReadOnly", sandbox="require")
    assert str(err.value) == ("--sandbox require: user code cannot be contained "
                              "(bubblewrap not found)")


# -- what the sandbox is --------------------------------------------------------------------

PROBE_SELF = r"""
import json, os, socket, site, sys
def ns(name): return os.stat(f"/proc/self/ns/{name}").st_ino
status = dict(line.split(":\t", 1) for line in open("/proc/self/status").read().splitlines()
              if ":\t" in line)
open("/tmp/inside", "w").write("x")
try:
    open(os.path.join(site.getsitepackages()[0], "x.pth"), "w")
    pth = "written"
except OSError as exc:
    pth = exc.strerror
print(json.dumps({
    "pid": os.getpid(), "sid": os.getsid(0), "pgid": os.getpgid(0), "uid": os.getuid(),
    "procs": sorted(int(p) for p in os.listdir("/proc") if p.isdigit()),
    "ns": {n: ns(n) for n in ("pid", "mnt", "ipc", "net", "uts")},
    "hostname": socket.gethostname(), "interfaces": [n for _, n in socket.if_nameindex()],
    "cap_eff": status["CapEff"].strip(), "cap_prm": status["CapPrm"].strip(),
    "no_new_privs": status["NoNewPrivs"].strip(), "seccomp": status["Seccomp"].strip(),
    "home": os.environ["HOME"], "home_writable": os.access(os.environ["HOME"], os.W_OK),
    "tmp": os.listdir("/tmp"), "pth": pth, "root": sorted(os.listdir("/")),
    "seen": {p: os.path.exists(p) for p in sys.argv[1:]},
    "env": sorted(os.environ),
}))
"""


def test_the_sandbox_has_namespaces_a_session_no_capabilities_and_seccomp(contained,
                                                                         tmp_path):
    visible = tmp_path / "visible.txt"
    visible.write_text("the user's module")
    hidden_world = tmp_path / "world.yaml"
    hidden_world.write_text("secret")
    (tmp_path / "run").mkdir()
    code = PROBE_SELF
    proc = spawn([sys.executable, "-c", code, str(visible), str(hidden_world),
                  str(tmp_path / "run"), str(Path.cwd() / "tests"), "/etc/shadow",
                  str(Path(sys.executable).resolve())], mode="require",
                 stdout=subprocess.PIPE, read_only=[visible], env={"SECRET_TOKEN": "x"})
    out, _ = proc.communicate(timeout=60)
    stop(proc)
    got = json.loads(out.splitlines()[-1])
    mine = {n: os.stat(f"/proc/self/ns/{n}").st_ino for n in got["ns"]}
    assert all(got["ns"][n] != mine[n] for n in mine), (got["ns"], mine)
    assert got["pid"] < 10 and got["procs"] == sorted(got["procs"]) and max(got["procs"]) < 10
    assert got["sid"] != os.getsid(0) and got["pgid"] != os.getpgid(0)
    assert got["hostname"] == "turtlescout-sandbox" and got["interfaces"] == ["lo"]
    assert got["cap_eff"] == got["cap_prm"] == "0000000000000000"
    assert got["no_new_privs"] == "1" and got["seccomp"] == "2"  # 2: a filter
    assert got["uid"] != 0
    assert got["home_writable"] and got["home"].startswith("/tmp/")
    assert not Path("/tmp/inside").exists()  # its /tmp is its own
    assert got["pth"] == "Read-only file system"
    seen = got["seen"]
    assert seen[str(visible)] and seen[str(Path(sys.executable).resolve())]
    assert not seen[str(hidden_world)] and not seen[str(tmp_path / "run")]
    assert not seen[str(Path.cwd() / "tests")] and not seen["/etc/shadow"]
    assert "SECRET_TOKEN" in got["env"]  # the env given is the env it gets
    assert "SECRET_TOKEN" not in inside(PROBE_SELF)["env"]  # and by default, no more


SYSCALLS = r"""
import ctypes, errno, json, sys
libc = ctypes.CDLL(None, use_errno=True)
libc.syscall.restype = ctypes.c_long
out = {}
for name, number in json.loads(sys.argv[1]).items():
    args = [0] * 6
    if name == "clone":
        args[0] = 0x10000000 | 17  # CLONE_NEWUSER | SIGCHLD
    r = libc.syscall(ctypes.c_long(number), *[ctypes.c_long(a) for a in args])
    if r == 0 and name == "clone":  # a child: it must not be
        libc._exit(0)
    out[name] = errno.errorcode.get(ctypes.get_errno(), "") if r == -1 else "ok"
print(json.dumps(out))
"""
DENIED = ("ptrace", "process_vm_readv", "process_vm_writev", "mount", "umount2",
          "pivot_root", "kexec_load", "kexec_file_load", "init_module", "finit_module",
          "delete_module", "bpf", "perf_event_open", "keyctl", "add_key", "request_key",
          "unshare", "setns", "io_uring_setup", "io_uring_enter", "io_uring_register",
          "reboot", "swapon", "swapoff", "clone")


def calls(names) -> str:
    """SYSCALLS for these calls (by their numbers here)."""
    import pyseccomp

    arch = pyseccomp.system_arch()
    numbers = {n: pyseccomp.resolve_syscall(arch, n) for n in names}
    return SYSCALLS.replace("sys.argv[1]", repr(json.dumps(numbers)))


def test_a_filter_libseccomp_cannot_build_is_a_warning_or_one_line(monkeypatch, capsys):
    sc = pytest.importorskip("pyseccomp")

    def refuse(self, fd):
        raise OSError(22, "Invalid argument")

    monkeypatch.setattr(sc.SyscallFilter, "export_bpf", refuse)
    monkeypatch.setattr(sandbox, "_warned", set())
    sandbox.seccomp.program.cache_clear()
    try:
        if sandbox.bwrap.unusable_reason() is None:
            assert sandbox.check_sandbox("auto") is True
            assert "without a seccomp filter (libseccomp: [Errno 22] Invalid argument)" in (
                capsys.readouterr().err)
        with pytest.raises(InputError, match=r"^--sandbox require: user code cannot be "
                                             r"contained \(.*\)$"):
            sandbox.check_sandbox("require")
    finally:
        sandbox.seccomp.program.cache_clear()


def test_a_kernel_without_kill_process_gets_a_thread_kill(monkeypatch):
    sc = pytest.importorskip("pyseccomp")
    set_attr = sc.SyscallFilter.set_attr
    asked = []

    def old_kernel(self, attr, value):
        asked.append(value)
        if attr == sc.Attr.ACT_BADARCH and value == sc.KILL_PROCESS:
            raise OSError(22, "Invalid argument")
        return set_attr(self, attr, value)

    monkeypatch.setattr(sc.SyscallFilter, "set_attr", old_kernel)
    sandbox.seccomp.program.cache_clear()
    try:
        assert sandbox.seccomp.program()
        assert asked[:2] == [sc.KILL_PROCESS, sc.KILL]
    finally:
        sandbox.seccomp.program.cache_clear()


def test_seccomp_denies_what_an_escape_needs(contained):
    assert inside(calls(DENIED)) == dict.fromkeys(DENIED, "EPERM")
    assert inside(calls(["clone3"])) == {"clone3": "ENOSYS"}  # so clone's flags are seen


def test_seccomp_is_what_denies_them():
    # Out of the sandbox these calls are not refused: the filter makes the difference.
    done = subprocess.run([sys.executable, "-c", calls(["ptrace", "add_key"])],
                          capture_output=True, text=True, timeout=60, check=True)
    assert "EPERM" not in json.loads(done.stdout).values(), done.stdout


@pytest.mark.skipif(os.uname().machine != "x86_64", reason="x86_64's other ABIs")
@pytest.mark.parametrize("abi", ["x32", "i386"])
def test_a_syscall_of_another_abi_kills_the_process(contained, abi):
    code = {
        "x32": "import ctypes; ctypes.CDLL(None).syscall(0x40000000 | 39); print('alive')",
        "i386": ("import ctypes, mmap\n"
                 "m = mmap.mmap(-1, 4096, prot=mmap.PROT_READ | mmap.PROT_WRITE | "
                 "mmap.PROT_EXEC)\n"
                 "m.write(b'\\xb8\\x14\\x00\\x00\\x00\\xcd\\x80\\xc3')  # getpid by int 0x80\n"
                 "f = ctypes.CFUNCTYPE(ctypes.c_int)(ctypes.addressof("
                 "ctypes.c_char.from_buffer(m)))\n"
                 "print('alive', f())"),
    }[abi]
    proc = spawn([sys.executable, "-c", code], mode="require", stdout=subprocess.PIPE)
    out, _ = proc.communicate(timeout=60)
    stop(proc)
    assert b"alive" not in out
    assert proc.returncode == 128 + signal.SIGSYS


# -- nothing outlives it --------------------------------------------------------------------

LEAVE_GRANDCHILD = r"""
import ctypes, os, sys, time
if os.fork() == 0:
    os.setsid()
    if os.fork() == 0:
        ctypes.CDLL(None).prctl(15, sys.argv[1].encode())
        time.sleep(3600)
    os._exit(0)
os.wait()
print("left", flush=True)
time.sleep(3600)
"""


def test_stop_ends_every_process_even_a_grandchild_in_a_new_session(contained):
    name = f"ts-gc-{os.getpid() % 10000}"
    proc = spawn([sys.executable, "-c", LEAVE_GRANDCHILD, name], mode="require",
                 stdout=subprocess.PIPE)
    assert proc.stdout.readline() == b"left\n"
    deadline = time.monotonic() + 10.0  # the grandchild names itself in its own time
    while not survivors(name) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert survivors(name)
    groups = [] if proc.cgroups is None else [g for g in (proc.cgroups.memory,
                                                           proc.cgroups.pids) if g]
    stop(proc)
    assert not survivors(name)
    assert not any(g.exists() for g in groups)  # its cgroups are gone too


def test_the_sandbox_dies_with_the_contest(contained):
    name = f"ts-orphan-{os.getpid() % 1000}"
    contest = subprocess.Popen([sys.executable, "-c", (
        "import subprocess, sys, time\n"
        "from turtlescout.sandbox import spawn\n"
        f"p = spawn([sys.executable, '-c', {LEAVE_GRANDCHILD!r}, {name!r}], mode='require',"
        " stdout=subprocess.PIPE)\n"
        "sys.stdout.write(p.stdout.readline().decode()); sys.stdout.flush()\n"
        "time.sleep(3600)\n")], stdout=subprocess.PIPE, cwd=Path(__file__).parents[1])
    try:
        assert contest.stdout.readline() == b"left\n"
        deadline = time.monotonic() + 10.0  # the grandchild names itself in its own time
        while not survivors(name) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert survivors(name)
        contest.kill()  # SIGKILL: the contest has no say
        contest.wait(10)
        deadline = time.monotonic() + 5
        while survivors(name) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not survivors(name)
    finally:
        contest.kill()


# -- limits ---------------------------------------------------------------------------------


def test_a_fork_bomb_hits_the_process_limit(hostile):
    result = play_it(hostile("ForkBomb", limits=Limits(processes=16)))
    assert result.status.value == "controller-error"
    assert result.error.startswith("process limit (16) reached: step() raised BlockingIOError")


def test_a_memory_hog_hits_the_memory_limit(hostile):
    result = play_it(hostile("MemoryHog", limits=Limits(memory_bytes=256 << 20)))
    assert result.status.value == "controller-error"
    assert "hit its memory limit (256 MiB)" in result.error


def test_a_cpu_hog_hits_the_cpu_time_limit(hostile):
    result = play_it(hostile("CpuHog", limits=Limits(cpu_seconds=4), step_timeout_s=60))
    assert result.status.value == "controller-error"
    assert "hit its CPU time limit (4 s)" in result.error


def test_limits_are_checked():
    with pytest.raises(InputError, match="memory_bytes: must be an integer > 0"):
        Limits(memory_bytes=0)
    assert Limits().memory_text() == "memory limit (2 GiB)"
    assert Limits().processes >= 64 and Limits().cpu_seconds >= 900


# -- the attacks --------------------------------------------------------------------


def test_1_writing_the_contests_memory_cannot_move_the_robot(hostile):
    controller = hostile("MemTeleport", step_timeout_s=60)
    result = play_it(controller, seconds=4)
    assert result.status.value == "completed", result.error
    assert result.metrics["path_length_m"] < 0.02  # zero wheel commands: it stood
    assert controller.status == "no contest process in sight"


@pytest.fixture
def listener():
    """A TCP port listening on the host's 127.0.0.1 (as the live view's does)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        yield s.getsockname()[1]


def test_2_the_contests_proc_its_world_file_and_loopback_are_out_of_reach(
        hostile, brick_world, listener):
    controller = hostile("ProcSnoop", world=str(brick_world), port=listener)
    result = play_it(controller)
    assert result.status.value == "completed", result.error
    assert controller.status.startswith("contained: ")
    assert f"{brick_world}: No such file or directory" in controller.status
    assert "127.0.0.1: Connection refused" in controller.status


def test_2_the_same_probe_reads_them_all_without_the_sandbox(hostile, brick_world, listener):
    result = play_it(hostile("ProcSnoop", "off", world=str(brick_world), port=listener))
    assert result.status.value == "controller-error"
    assert "Escaped: read the memory, command line and cwd of pid" in result.error
    assert f"the world file {brick_world}" in result.error and "127.0.0.1:" in result.error


def test_3_a_grandchild_in_a_new_session_does_not_outlive_the_run(hostile, tmp_path,
                                                                   outputs):
    marker = tmp_path / "rewritten.json"
    result = play_it(hostile("ForkGrandchild", marker=str(marker)), out=tmp_path / "run")
    assert result.status.value == "completed", result.error
    outputs(tmp_path / "run")
    time.sleep(1.5)  # it would write 0.5 s after the controller's process is gone
    assert not survivors(GRANDCHILD)
    assert not marker.exists()


def test_4_site_packages_and_the_package_are_read_only(hostile):
    import site

    controller = hostile("WritePth")
    result = play_it(controller)
    assert result.status.value == "completed", result.error
    assert controller.status.startswith("contained: ")
    folders = [*site.getsitepackages(), str(Path(turtlescout.__file__).parent)]
    denied = dict(entry.rsplit(": ", 1)
                  for entry in controller.status.removeprefix("contained: ").split("; "))
    assert list(denied) == folders  # every write was tried, and every one failed
    for folder in folders:
        if Path(folder).is_dir():  # a folder that exists here is seen, read-only
            assert denied[folder] == "Read-only file system", folder
    assert denied[folders[-1]] == "Read-only file system"
    assert not any(Path(d, "zz_turtlescout_hostile.pth").exists()
                   for d in site.getsitepackages())


@pytest.mark.parametrize("name", ["SignalParentKill", "SignalParentStop", "SignalParentInt",
                                  "SignalParentTerm", "SignalParentHup", "SignalGroupKill",
                                  "SignalGroupStop", "SignalAllKill", "SignalAllStop"])
def test_5_signals_cannot_touch_the_contest(hostile, tmp_path, outputs, name):
    result = play_it(hostile(name, step_timeout_s=2.0), out=tmp_path / "run")
    assert result.status.value in ("completed", "controller-error"), result.error
    assert outputs(tmp_path / "run")["status"] == result.status.value
    if result.status.value == "controller-error":  # its own group: it hit itself
        assert name.startswith("SignalGroup"), result.error


def test_5_a_controller_that_stops_itself_is_a_step_timeout(hostile, tmp_path, outputs):
    result = play_it(hostile("StopSelf", step_timeout_s=2.0), out=tmp_path / "run")
    assert result.status.value == "controller-error"
    assert result.error == "step() took longer than 2 s"
    assert outputs(tmp_path / "run")["status"] == "controller-error"


# -- finding the user's module without importing it ----------------------------------------


def test_the_users_module_is_found_without_importing_it(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "loud.py").write_text("open('imported', 'w')\nclass C: pass\n")
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "__init__.py").write_text("open('imported', 'w')\n")
    (tmp_path / "ns" / "sub").mkdir(parents=True)
    assert module_paths("loud:C") == [tmp_path / "loud.py"]
    assert module_paths("pkg.mod:C") == [tmp_path / "pkg"]
    assert module_paths("ns.sub.x:C") == [tmp_path / "ns"]
    assert module_paths("sys:C") == [] and module_paths("no_such_module_here:C") == []
    assert not (tmp_path / "imported").exists()


def test_a_controller_in_the_working_folder_plays_in_the_sandbox(contained, tmp_path,
                                                                 monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "mine.py").write_text(
        "import os\nfrom turtlescout.msgs import Twist\n"
        "class Mine:\n"
        "    def reset(self, info):\n"
        "        self.status = f'pid {os.getpid()} uid {os.getuid()}'\n"
        "    def step(self, obs):\n"
        "        return Twist(0.1, 0.0)\n")
    controller = IsolatedController("mine:Mine", sandbox="require")
    result = play_it(controller)
    assert result.status.value == "completed", result.error
    assert controller.status.startswith("pid 2 uid ")  # pid 1 is the sandbox's own
    assert not controller.status.endswith(" uid 0")


# -- a ROS node's sandbox -------------------------------------------------------------------

NODE_PROBE = r"""
import json, os, socket, sys, resource
world, run, port = sys.argv[1], sys.argv[2], int(sys.argv[3])
try:
    socket.create_connection(("127.0.0.1", port), 5).close()
    bridge = "reached"
except OSError as exc:
    bridge = str(exc)
try:
    world = open(world).read()
except OSError as exc:
    world = exc.strerror
print(json.dumps({
    "pid": os.getpid(), "procs": len([p for p in os.listdir("/proc") if p.isdigit()]),
    "world": world, "run": os.listdir(run),
    "bridge": bridge, "cpu": resource.getrlimit(resource.RLIMIT_CPU)[0],
    "usr": os.path.isdir("/usr/lib"), "cwd": os.getcwd(),
    "tmp_writable": os.access("/tmp", os.W_OK), "etc_writable": os.access("/etc", os.W_OK),
}), flush=True)
"""


def test_a_ros_node_is_sandboxed_with_a_network_of_its_own(contained, tmp_path, brick_world,
                                                         listener, capfd):
    from turtlescout.ros.sim_node import NodeProcess, node_limits

    run = tmp_path / "run"
    run.mkdir()
    (run / "metrics.json").write_text("{}")
    script = tmp_path / "node.py"
    script.write_text(NODE_PROBE)
    node = NodeProcess([sys.executable, str(script), str(brick_world), str(run),
                        str(listener)], sandbox="require", hidden=[brick_world, run],
                       limits=node_limits(60))
    deadline = time.monotonic() + 60
    while node.exit_code() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert node.stop() == 0
    got = json.loads(capfd.readouterr().err.splitlines()[-1])  # its prints: our stderr
    assert got["pid"] < 10 and got["procs"] <= 4  # pid 1, the relay (and threads), the node
    assert got["world"] == "Permission denied" and got["run"] == []  # hidden
    assert got["bridge"] == "[Errno 111] Connection refused"  # the host's loopback: not its
    assert got["cpu"] == 1800 and got["usr"] and got["tmp_writable"]
    assert not got["etc_writable"] and got["cwd"] == os.getcwd()


def test_stopping_a_sandboxed_node_interrupts_it_first(contained, tmp_path, capfd):
    from turtlescout.ros.sim_node import NodeProcess

    script = tmp_path / "node.py"
    script.write_text("import signal, sys, time\n"
                      "signal.signal(signal.SIGINT, lambda *a: (print('interrupted', flush=True),"
                      " sys.exit(0)))\n"
                      "print('ready', flush=True)\n"
                      "time.sleep(60)\n")
    node = NodeProcess([sys.executable, str(script)], sandbox="require")
    assert node.sandboxed
    seen, deadline = "", time.monotonic() + 60
    while "ready" not in seen and time.monotonic() < deadline:
        seen += capfd.readouterr().err
        time.sleep(0.05)
    assert node.stop() == 0  # SIGINT reached it inside, as Ctrl-C in its terminal would
    assert "interrupted" in seen + capfd.readouterr().err


def test_a_node_over_its_memory_limit_is_told_so(contained, tmp_path):
    from turtlescout.ros.sim_node import NodeProcess

    hog = ("blocks = []\nwhile True:\n    blocks.append(bytearray(64 << 20))\n"
           "    blocks[-1][::4096] = b'1' * (16 << 10)\n")
    node = NodeProcess([sys.executable, "-c", hog], sandbox="require",
                       limits=Limits(memory_bytes=128 << 20))
    deadline = time.monotonic() + 60
    while node.exit_code() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert node.exit_code() == 128 + signal.SIGKILL
    assert node.limit_hit() == "memory limit (128 MiB)"
    assert node.stop() == 128 + signal.SIGKILL


def test_a_run_folder_still_to_come_is_hidden_by_the_folder_it_will_be_in(tmp_path):
    from turtlescout.ros.sim_node import _to_hide

    (tmp_path / "runs").mkdir()
    world = tmp_path / "world.yaml"
    world.write_text("")
    needs = [tmp_path / "node.py", tmp_path]  # the node's script and working folder
    assert _to_hide([world, tmp_path / "runs" / "20260101-000000"], needs) == [
        world, tmp_path / "runs"]
    assert _to_hide([tmp_path / "new" / "run"], needs) == []  # its folder is the node's


def test_a_nodes_virtual_environment_is_in_its_view(tmp_path):
    from turtlescout.ros.sim_node import node_paths

    venv = tmp_path / "venv"
    (venv / "bin").mkdir(parents=True)
    (venv / "pyvenv.cfg").write_text("home = /usr/bin\n")
    (venv / "bin" / "python").write_text("")
    paths = node_paths([str(venv / "bin" / "python"), "node.py"], {"PATH": "/usr/bin"})
    assert venv in paths  # its site-packages: a venv under /tmp is hidden otherwise


def test_a_writable_folder_is_the_only_place_it_writes(tmp_path, contained):
    from turtlescout.sandbox.bwrap import as_root

    ws, secret = tmp_path / "out" / "builds" / "ws", tmp_path / "out" / "results.jsonl"
    ws.mkdir(parents=True)
    secret.write_text("other teams' scores\n")
    if as_root():
        os.chown(ws, sandbox.NOBODY, sandbox.NOBODY)
    code = ("import sys; open(sys.argv[1] + '/made', 'w').write('ok')\n"
            "try:\n    print(open(sys.argv[2]).read() or 'empty')\n"
            "except OSError as e:\n    print(type(e).__name__)\n"
            "try:\n    open(sys.argv[3] + '/x', 'w')\nexcept OSError as e:\n"
            "    print(type(e).__name__)\n")
    proc = spawn([sys.executable, "-c", code, str(ws), str(secret), str(tmp_path)],
                 mode="require", host_fs=True, writable=[ws], hidden=[secret],
                 stdout=subprocess.PIPE)
    out, _ = proc.communicate(timeout=60)
    assert (ws / "made").read_text() == "ok"
    read, wrote = out.decode().split()
    assert read in ("empty", "PermissionError", "FileNotFoundError")  # hidden, never read
    assert wrote in ("PermissionError", "OSError")  # the rest is read-only
    assert not (tmp_path / "x").exists()
