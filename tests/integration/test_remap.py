"""Names are ROS names the launch file remaps: `task_remapped_camera.yaml` moves the camera's
four topics under /wrist_camera for every node (the sim bridge publishes there, each camera node
reads there), and the cell still cuts the cake. A real rclpy client sees the graph: the remapped
topics with their publisher and readers, and nothing left on the default names."""
from __future__ import annotations

from test_tool_use import assert_no_error_lines

MOVED = {
    "/camera/color/image_raw": ("/wrist_camera/color/image_raw", {"detector", "gat_segmenter", "debug_overlay"}),
    "/camera/color/camera_info": ("/wrist_camera/color/camera_info", {"detector", "gat_segmenter"}),
    "/camera/depth/image_raw": ("/wrist_camera/depth/image_raw",
                                {"detector", "gat_segmenter", "grasp_proposer", "primitive_executor"}),
    "/camera/depth/camera_info": ("/wrist_camera/depth/camera_info", {"grasp_proposer", "primitive_executor"}),
}


def test_cut_cake_runs_with_the_camera_topics_remapped(launch, client_for):
    l = launch("task_remapped_camera.yaml")
    l.wait_up(120)
    c = client_for(l)
    n = c.node

    def ends(topic):
        return ({i.node_name for i in n.get_publishers_info_by_topic(topic)},
                {i.node_name for i in n.get_subscriptions_info_by_topic(topic)})

    def matched():
        return all(ends(new)[0] == {"sim_bridge"} and readers <= ends(new)[1] for new, readers in MOVED.values())

    try:
        c.spin_until(matched, 30, "the remapped camera topics with their publisher and readers")
    except AssertionError:
        raise AssertionError({new: ends(new) for new, _ in MOVED.values()})
    topics = dict(n.get_topic_names_and_types())
    for old in MOVED:
        assert old not in topics, (old, "still in the graph", ends(old))
    rc = l.wait_exit(420)
    out = l.output()
    assert rc == 0, out[-6000:]
    assert "task: applied: done: cut cake" in out, out[-6000:]
    # each camera service logs the name it reads depth on
    for node in ("detector", "gat_segmenter", "grasp_proposer"):
        assert any(line.startswith(f"[{node}] ") and "on /wrist_camera/depth/image_raw" in line
                   for line in l.lines), node
    assert_no_error_lines(l)
