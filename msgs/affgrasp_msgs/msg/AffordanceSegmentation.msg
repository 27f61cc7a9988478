# The graspable and functional parts of the object chosen for a task.
std_msgs/Header header             # the image's stamp and optical frame
string object_id                   # ObjectDetection.id of the chosen object
string affordance                  # the task's affordance: cut, scoop, pound, support, screw, contain, stick
float32 score                      # how certain the functional area is, 0..1 (see gat_segmenter README)
sensor_msgs/RegionOfInterest box   # the object's box in the image; both masks are its size
sensor_msgs/Image graspable_mask   # mono8, the size of box, 255 = graspable part
sensor_msgs/Image functional_mask  # mono8, the size of box, 255 = functional part
geometry_msgs/Point graspable_point   # centroid of the graspable part in base_link, m
geometry_msgs/Point functional_point  # centroid of the functional part in base_link, m
