//! The project's own interfaces, `msgs/affgrasp_msgs` (a ROS 2 interface package).

use serde::{Deserialize, Serialize};

use super::standard::{Header, Image, Point, Pose, RegionOfInterest};
use super::{ros_message, RosService};

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ObjectDetection {
    pub id: String,
    pub label: String,
    pub score: f32,
    pub r#box: RegionOfInterest,
    pub mask: Image,
    pub centroid: Point,
}
ros_message!(ObjectDetection, "affgrasp_msgs", "ObjectDetection");

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ObjectDetectionArray {
    pub header: Header,
    pub target_id: String,
    pub detections: Vec<ObjectDetection>,
}
ros_message!(
    ObjectDetectionArray,
    "affgrasp_msgs",
    "ObjectDetectionArray"
);

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct AffordanceSegmentation {
    pub header: Header,
    pub object_id: String,
    pub affordance: String,
    pub score: f32,
    pub graspable_mask: Image,
    pub functional_mask: Image,
}
ros_message!(
    AffordanceSegmentation,
    "affgrasp_msgs",
    "AffordanceSegmentation"
);

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GraspCandidate {
    pub pose: Pose,
    pub width: f64,
    pub score: f32,
    pub object_id: String,
    pub part: String,
}
ros_message!(GraspCandidate, "affgrasp_msgs", "GraspCandidate");

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GraspCandidateArray {
    pub header: Header,
    pub grasps: Vec<GraspCandidate>,
}
ros_message!(GraspCandidateArray, "affgrasp_msgs", "GraspCandidateArray");

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ProposeGraspsRequest {
    pub object_id: String,
    pub handover: bool,
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ProposeGraspsResponse {
    pub grasps: GraspCandidateArray,
    pub success: bool,
    pub message: String,
}
impl ros2_client::Message for ProposeGraspsRequest {}
impl ros2_client::Message for ProposeGraspsResponse {}

pub struct ProposeGrasps;
impl RosService for ProposeGrasps {
    const PACKAGE: &'static str = "affgrasp_msgs";
    const NAME: &'static str = "ProposeGrasps";
    type Request = ProposeGraspsRequest;
    type Response = ProposeGraspsResponse;
}
