# Every object found in one camera frame. header: the image's stamp and optical frame.
std_msgs/Header header
string target_id                   # id of the detection recognised as the task's target, "" if none
ObjectDetection[] detections
