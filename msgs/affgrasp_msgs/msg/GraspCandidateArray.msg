# Grasps sorted by score, best first.
std_msgs/Header header             # frame_id: base_link
GraspCandidate[] grasps
