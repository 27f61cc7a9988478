# One 6-DoF parallel-jaw grasp.
geometry_msgs/Pose pose            # tool-centre-point pose in the header's frame (base_link); z = approach
float64 width                      # opening between the fingers at the grasp, metres
float32 score                      # grasp quality, 0..1, higher is better
string object_id                   # ObjectDetection.id of the object it grasps
string part                        # part it grasps: "grasp" (handle) or the functional affordance (handover)
