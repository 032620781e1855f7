"""Both srms nodes with the shipped parameters (a normal ROS 2 install):

    ros2 launch srms_modal_ros srms.launch.py [params_file:=my_stack.yaml] [use_sim_time:=true]
                                              [start_paused:=false]

``params_file`` (default: the installed config/default.yaml) goes to both nodes: a
``/**:`` file, or a stack file with ``srms_sim:`` / ``srms_modal:`` sections.
``use_sim_time`` (default true): the simulator owns time and publishes /clock
(its own use_sim_time stays false); the modal node, and any node started with
use_sim_time:=true, follows it. false: no /clock, every node on wall time.

robot_state_publisher publishes the TF frames of the rigid arm from ``joint_states``. Its
``robot_description`` is the URDF of the same parameter file, written at launch by
``srms urdf --params <params_file> --output -``; its own copy of the topic is remapped to
``robot_state_publisher/robot_description``, so that ``/robot_description`` stays the
simulator's (the model in force, republished at every rebuild). After a change of the arm's
geometry, set robot_state_publisher's ``robot_description`` parameter again (or relaunch).
Checked by test/test_package.py without `launch` being importable.
"""
import os

from ament_index_python.packages import get_package_prefix, get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import Command, LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

PACKAGE = "srms_modal_ros"


def generate_launch_description():
    params_file = LaunchConfiguration("params_file")
    use_sim_time = ParameterValue(LaunchConfiguration("use_sim_time"), value_type=bool)
    start_paused = ParameterValue(LaunchConfiguration("start_paused"), value_type=bool)
    srms = os.path.join(get_package_prefix(PACKAGE), "lib", PACKAGE, "srms")      # setup.cfg: install_scripts
    urdf = ParameterValue(Command([srms, " urdf --output - --params ", params_file]), value_type=str)
    return LaunchDescription([
        DeclareLaunchArgument(
            "params_file", default_value=os.path.join(get_package_share_directory(PACKAGE), "config", "default.yaml"),
            description="ROS 2 parameter file for both nodes (/**: or srms_sim:/srms_modal: sections)"),
        DeclareLaunchArgument("use_sim_time", default_value="true",
                              description="the simulator publishes /clock and the other nodes follow it"),
        DeclareLaunchArgument("start_paused", default_value="false",
                              description="start the simulator paused (advance with ~/step)"),
        Node(package=PACKAGE, executable="srms_sim_node", name="srms_sim", output="screen",
             parameters=[params_file, {"use_sim_time": False, "publish_clock": use_sim_time,
                                       "start_paused": start_paused}]),
        Node(package=PACKAGE, executable="srms_modal_node", name="srms_modal", output="screen",
             parameters=[params_file, {"use_sim_time": use_sim_time}]),
        Node(package="robot_state_publisher", executable="robot_state_publisher", name="robot_state_publisher",
             output="screen", parameters=[{"robot_description": urdf, "use_sim_time": use_sim_time}],
             remappings=[("robot_description", "robot_state_publisher/robot_description")]),
    ])
