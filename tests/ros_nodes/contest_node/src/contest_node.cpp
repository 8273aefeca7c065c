// contest_node: a small MIE 443 contest 1 style node, turtlescout's stand-in for a
// team's contest1.cpp.
//
// It drives forward at 0.2 m/s, turns left at 0.5 rad/s while the laser sees
// something closer than 0.7 m ahead, and backs up for about a second when a bumper
// is pressed (and for as long as one stays pressed). On stdout (flushed) it prints "BUMPER <bumper> <state>" for every
// bumper event and "SCAN <n>" every 50 scans. It stops after the private parameter
// ~duration seconds (default 60) of ROS time, which is simulated time when
// use_sim_time is set, or on SIGINT/SIGTERM, and publishes a zero velocity first.

#include <ros/ros.h>

#include <geometry_msgs/Twist.h>
#include <kobuki_msgs/BumperEvent.h>
#include <nav_msgs/Odometry.h>
#include <sensor_msgs/LaserScan.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <csignal>
#include <iostream>
#include <iterator>
#include <limits>

namespace {

constexpr double kForwardSpeed = 0.2;      // m/s
constexpr double kTurnSpeed = 0.5;         // rad/s, positive is left
constexpr double kBackupSpeed = -0.1;      // m/s
constexpr double kBackupTime = 1.0;        // s
constexpr double kObstacleDistance = 0.7;  // m
constexpr double kFrontHalfAngle = 15.0 * M_PI / 180.0;  // rad either side of ahead
constexpr int kScanReportEvery = 50;

std::atomic<bool> g_stop_requested{false};

void onSignal(int) { g_stop_requested = true; }

struct RobotState {
    double front_min_range = std::numeric_limits<double>::infinity();
    int scans = 0;
    double x = 0.0;
    double y = 0.0;
    double yaw = 0.0;
    bool bumper_pressed[3] = {false, false, false};
    ros::Time backup_until;
};

RobotState g_state;

void bumperCallback(const kobuki_msgs::BumperEvent::ConstPtr& msg) {
    std::cout << "BUMPER " << static_cast<int>(msg->bumper) << " "
              << static_cast<int>(msg->state) << std::endl;
    if (msg->bumper < 3) {
        g_state.bumper_pressed[msg->bumper] = (msg->state == kobuki_msgs::BumperEvent::PRESSED);
    }
    if (msg->state == kobuki_msgs::BumperEvent::PRESSED) {
        g_state.backup_until = ros::Time::now() + ros::Duration(kBackupTime);
    }
}

void laserCallback(const sensor_msgs::LaserScan::ConstPtr& msg) {
    double nearest = std::numeric_limits<double>::infinity();
    for (size_t i = 0; i < msg->ranges.size(); ++i) {
        const double angle = msg->angle_min + i * msg->angle_increment;
        const double range = msg->ranges[i];
        if (std::fabs(angle) <= kFrontHalfAngle && !std::isnan(range)) {
            nearest = std::min(nearest, range);
        }
    }
    g_state.front_min_range = nearest;
    ++g_state.scans;
    if (g_state.scans % kScanReportEvery == 0) {
        std::cout << "SCAN " << g_state.scans << std::endl;
    }
}

void odomCallback(const nav_msgs::Odometry::ConstPtr& msg) {
    g_state.x = msg->pose.pose.position.x;
    g_state.y = msg->pose.pose.position.y;
    const auto& q = msg->pose.pose.orientation;
    g_state.yaw = std::atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z));
}

bool anyBumperPressed() {
    return std::any_of(std::begin(g_state.bumper_pressed), std::end(g_state.bumper_pressed),
                       [](bool pressed) { return pressed; });
}

geometry_msgs::Twist decide(const ros::Time& now) {
    geometry_msgs::Twist cmd;
    if (now < g_state.backup_until || anyBumperPressed()) {
        cmd.linear.x = kBackupSpeed;
    } else if (g_state.front_min_range < kObstacleDistance) {
        cmd.angular.z = kTurnSpeed;
    } else {
        cmd.linear.x = kForwardSpeed;
    }
    return cmd;
}

}  // namespace

int main(int argc, char** argv) {
    // Our own signal handler, so that Ctrl-C still lets us stop the robot first.
    ros::init(argc, argv, "contest_node", ros::init_options::NoSigintHandler);
    std::signal(SIGINT, onSignal);
    std::signal(SIGTERM, onSignal);

    ros::NodeHandle nh;
    ros::NodeHandle private_nh("~");
    double duration = 60.0;
    private_nh.param("duration", duration, 60.0);

    ros::Subscriber bumper_sub = nh.subscribe("mobile_base/events/bumper", 10, &bumperCallback);
    ros::Subscriber laser_sub = nh.subscribe("scan", 10, &laserCallback);
    ros::Subscriber odom_sub = nh.subscribe("odom", 1, &odomCallback);
    ros::Publisher vel_pub = nh.advertise<geometry_msgs::Twist>("cmd_vel_mux/input/teleop", 1);

    // Under use_sim_time, ROS time is zero until the first /clock message.
    while (ros::ok() && !g_stop_requested && !ros::Time::isValid()) {
        ros::WallDuration(0.01).sleep();
    }
    const ros::Time start = ros::Time::now();
    ROS_INFO("contest_node: running for %.1f s", duration);

    ros::Rate loop_rate(10);
    while (ros::ok() && !g_stop_requested) {
        ros::spinOnce();
        const ros::Time now = ros::Time::now();
        if ((now - start).toSec() >= duration) {
            break;
        }
        vel_pub.publish(decide(now));
        loop_rate.sleep();
    }

    // Stop the robot before leaving; give the publisher a moment to send it.
    vel_pub.publish(geometry_msgs::Twist());
    ros::WallDuration(0.2).sleep();
    std::cout << "STOPPED " << g_state.scans << " scans" << std::endl;
    ROS_INFO("contest_node: stopped at x=%.2f y=%.2f yaw=%.2f", g_state.x, g_state.y, g_state.yaw);
    ros::shutdown();
    return 0;
}
