# One object found in a camera image.
string id                          # unique within one detection array, e.g. "obj_3"
string label                       # recognised class name, or "object" for a class-agnostic proposal
float32 score                      # confidence of the label, 0..1
sensor_msgs/RegionOfInterest box   # bounding box, image pixels
sensor_msgs/Image mask             # mono8, the size of box, 255 where the object is
geometry_msgs/Point centroid       # object centroid in the camera optical frame (the header's frame), m
geometry_msgs/Point base_centroid  # centre of the object's box in base_link (from the table up), m
geometry_msgs/Vector3 base_size    # axis-aligned extent of the object's points in base_link, m
