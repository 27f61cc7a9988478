"""A real rclpy client lists the running graph of launch_configs/full_cell.yaml: every node of
the launch file, and every topic and service with the type and the node a ROS 2 tool shows."""
from __future__ import annotations

NODES = {"sim_bridge", "primitive_executor", "detector", "gat_segmenter", "grasp_proposer", "state_publisher",
         "debug_overlay", "camera_calibrator"}
# What only the sim's judge (and a viewer) may read: a real cell has no such signal.
GROUND_TRUTH_TOPICS = {"/sim/ground_truth/holding", "/sim/ground_truth/tf"}


def is_ground_truth(topic: str) -> bool:
    return topic in GROUND_TRUTH_TOPICS or "ground_truth" in topic or "trial_outcome" in topic

# topic -> (type, the publishing nodes, subscribing nodes among others)
TOPICS = {
    "/clock": ("rosgraph_msgs/msg/Clock", {"sim_bridge"}, set()),
    "/joint_states": ("sensor_msgs/msg/JointState", {"sim_bridge"},
                      {"primitive_executor", "state_publisher", "camera_calibrator"}),
    "/camera_calibrator/camera_pose": ("geometry_msgs/msg/TransformStamped", {"camera_calibrator"},
                                       {"state_publisher"}),
    "/robot_description": ("std_msgs/msg/String", {"state_publisher"}, set()),
    "/tf_static": ("tf2_msgs/msg/TFMessage", {"state_publisher"}, set()),
    "/tf": ("tf2_msgs/msg/TFMessage", {"state_publisher"}, set()),
    "/sim/ground_truth/tf": ("tf2_msgs/msg/TFMessage", {"sim_bridge"}, set()),
    "/debug_overlay/markers": ("visualization_msgs/msg/MarkerArray", {"debug_overlay"}, set()),
    "/primitive_executor/chosen_grasp": ("geometry_msgs/msg/PoseStamped", {"primitive_executor"}, {"debug_overlay"}),
    "/camera/color/image_raw": ("sensor_msgs/msg/Image", {"sim_bridge"}, {"detector", "gat_segmenter"}),
    "/camera/depth/image_raw": ("sensor_msgs/msg/Image", {"sim_bridge"},
                                {"detector", "grasp_proposer", "camera_calibrator"}),
    "/camera/color/camera_info": ("sensor_msgs/msg/CameraInfo", {"sim_bridge"}, {"detector", "gat_segmenter"}),
    "/camera/depth/camera_info": ("sensor_msgs/msg/CameraInfo", {"sim_bridge"}, {"grasp_proposer"}),
    "/camera/pose": ("geometry_msgs/msg/PoseStamped", {"sim_bridge"}, set()),
    "/sim/ground_truth/holding": ("std_msgs/msg/Bool", {"sim_bridge"}, set()),
    "/arm_controller/joint_trajectory": ("trajectory_msgs/msg/JointTrajectory", {"primitive_executor"},
                                         {"sim_bridge"}),
    "/gripper_controller/joint_trajectory": ("trajectory_msgs/msg/JointTrajectory", {"primitive_executor"},
                                             {"sim_bridge"}),
    "/primitive_executor/task": ("std_msgs/msg/String", {"primitive_executor"}, {"debug_overlay"}),
    "/affgrasp/status": ("diagnostic_msgs/msg/DiagnosticStatus", {"primitive_executor"}, set()),
    "/affgrasp/task": ("std_msgs/msg/String", set(), {"primitive_executor"}),
    "/primitive_executor/pick_pose": ("geometry_msgs/msg/PoseStamped", set(), {"primitive_executor"}),
    "/primitive_executor/place_pose": ("geometry_msgs/msg/PoseStamped", set(), {"primitive_executor"}),
    "/detector/detections": ("affgrasp_msgs/msg/ObjectDetectionArray", {"detector"}, set()),
    "/gat_segmenter/affordance_masks": ("affgrasp_msgs/msg/AffordanceSegmentation", {"gat_segmenter"}, set()),
    "/grasp_proposer/grasp_candidates": ("affgrasp_msgs/msg/GraspCandidateArray", {"grasp_proposer"}, set()),
}

SERVICES = {
    "/sim_bridge/reset_scene": "std_srvs/srv/Trigger",
    "/sim_bridge/trial_outcome": "std_srvs/srv/Trigger",
    "/sim_bridge/save_frame": "std_srvs/srv/Trigger",
    "/grasp_proposer/propose_grasps": "affgrasp_msgs/srv/ProposeGrasps",
    "/detector/detect_objects": "affgrasp_msgs/srv/DetectObjects",
    "/gat_segmenter/segment_affordances": "affgrasp_msgs/srv/SegmentAffordances",
}


def test_rclpy_sees_every_node_topic_and_service_with_its_type(launch, client_for):
    l = launch("full_cell.yaml")
    l.wait_up()
    c = client_for(l)
    n = c.node

    def graph_complete():
        names = {name for name, _ns in n.get_node_names_and_namespaces()}
        topics = dict(n.get_topic_names_and_types())
        services = dict(n.get_service_names_and_types())
        # a writer shows as _NODE_NAME_UNKNOWN_ until its node's latest announcement arrived
        named = all(i.node_name != "_NODE_NAME_UNKNOWN_"
                    for t in TOPICS for i in n.get_publishers_info_by_topic(t))
        return NODES <= names and set(TOPICS) <= set(topics) and set(SERVICES) <= set(services) and named

    try:
        c.spin_until(graph_complete, 30, "the whole graph")
    except AssertionError:
        names = sorted(n.get_node_names_and_namespaces())
        raise AssertionError(f"nodes {names}\ntopics {sorted(n.get_topic_names_and_types())}\n"
                             f"services {sorted(n.get_service_names_and_types())}")
    topics = dict(n.get_topic_names_and_types())
    for topic, (ty, pubs, subs) in TOPICS.items():
        types = topics[topic]
        if topic == "/clock":
            # ros2-client's spinner always reads /clock as builtin_interfaces/Time (the same bytes
            # as rosgraph_msgs/Clock under another type name; docs/limitations.md).
            types = [t for t in types if t != "builtin_interfaces/msg/Time"]
        assert types == [ty], (topic, topics[topic])
        seen_pubs = {i.node_name for i in n.get_publishers_info_by_topic(topic)}
        seen_subs = {i.node_name for i in n.get_subscriptions_info_by_topic(topic)}
        # exactly these publishers: the executor is the only node that commands the arm
        assert seen_pubs == pubs, (topic, "publishers", seen_pubs)
        assert subs <= seen_subs, (topic, "subscribers", seen_subs)
    services = dict(n.get_service_names_and_types())
    for srv, ty in SERVICES.items():
        assert services[srv] == [ty], (srv, services[srv])


def test_no_node_of_the_cell_reads_the_sims_ground_truth(launch, client_for):
    """Every subscription of the cell's nodes (all but the sim bridge), on every topic of the
    running graph: none is on a ground-truth topic, and the ground-truth topic is there (so the
    check looks at a graph that has it)."""
    l = launch("full_cell.yaml")
    l.wait_up()
    c = client_for(l)
    n = c.node
    cell = NODES - {"sim_bridge"}

    def ready():
        names = {name for name, _ns in n.get_node_names_and_namespaces()}
        topics = dict(n.get_topic_names_and_types())
        return NODES <= names and GROUND_TRUTH_TOPICS <= set(topics) and \
            any(i.node_name == "primitive_executor" for i in n.get_subscriptions_info_by_topic("/joint_states"))

    c.spin_until(ready, 30, "the whole graph")
    readers = {}
    for topic, _types in n.get_topic_names_and_types():
        for info in n.get_subscriptions_info_by_topic(topic):
            readers.setdefault(info.node_name, set()).add(topic)
    assert cell <= set(readers), readers
    for node in cell:
        bad = {t for t in readers[node] if is_ground_truth(t)}
        assert not bad, (node, bad)
    assert "/joint_states" in readers["primitive_executor"]
