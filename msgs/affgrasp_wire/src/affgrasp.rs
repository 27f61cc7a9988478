//! The project's own interfaces, `msgs/affgrasp_msgs` (a ROS 2 interface package).

use serde::{Deserialize, Serialize};

use super::standard::{Header, Image, Point, Pose, RegionOfInterest, Vector3};
use super::{ros_message, RosService};

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ObjectDetection {
    pub id: String,
    pub label: String,
    pub score: f32,
    pub r#box: RegionOfInterest,
    pub mask: Image,
    pub centroid: Point,
    pub base_centroid: Point,
    pub base_size: Vector3,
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
    pub r#box: RegionOfInterest,
    pub graspable_mask: Image,
    pub functional_mask: Image,
    pub graspable_point: Point,
    pub functional_point: Point,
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

/// A service response that says whether the call succeeded and, if not, why (`success`,
/// `message`): the cell's perception services.
pub trait Outcome {
    /// The response of a failed call: `success: false`, `reason` as its message, the rest empty.
    fn failed(reason: String) -> Self;
}

macro_rules! outcome {
    ($($resp:ident),*) => {$(
        impl Outcome for $resp {
            fn failed(reason: String) -> Self {
                Self { success: false, message: reason, ..Default::default() }
            }
        }
    )*};
}

/// Declares the request and response types of a service and its `RosService` marker.
macro_rules! ros_service {
    ($marker:ident, $name:literal, $req:ident { $($rf:ident : $rt:ty),* $(,)? }, $resp:ident { $($sf:ident : $st:ty),* $(,)? }) => {
        #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
        pub struct $req { $(pub $rf: $rt),* }
        #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
        pub struct $resp { $(pub $sf: $st),* }
        $crate::dds_message!($req);
        $crate::dds_message!($resp);
        pub struct $marker;
        impl RosService for $marker {
            const PACKAGE: &'static str = "affgrasp_msgs";
            const NAME: &'static str = $name;
            type Request = $req;
            type Response = $resp;
        }
    };
}

ros_service!(
    DetectObjects,
    "DetectObjects",
    DetectObjectsRequest { target: String },
    DetectObjectsResponse {
        detections: ObjectDetectionArray,
        success: bool,
        message: String
    }
);

ros_service!(
    SegmentAffordances, "SegmentAffordances",
    SegmentAffordancesRequest { detections: ObjectDetectionArray, affordance: String, handover: bool },
    SegmentAffordancesResponse { chosen: AffordanceSegmentation, scores: Vec<f32>, success: bool, message: String }
);

ros_service!(
    ProposeGrasps,
    "ProposeGrasps",
    ProposeGraspsRequest {
        segmentation: AffordanceSegmentation,
        handover: bool
    },
    ProposeGraspsResponse {
        grasps: GraspCandidateArray,
        success: bool,
        message: String
    }
);

outcome!(
    DetectObjectsResponse,
    SegmentAffordancesResponse,
    ProposeGraspsResponse
);
