"""The paper's "correct affordance" judge: the segmenter's predicted graspable and functional areas
against the object's true parts, rendered by the sim (`/sim_bridge/part_labels`).

Pure functions over the sim's label image and the segmenter's `AffordanceSegmentation` (as read
back from a bag of `/gat_segmenter/affordance_masks`), so that the judge is tested without DDS.
"""
from __future__ import annotations

import base64
import zlib
from pathlib import Path

import numpy as np

IOU_FLOOR = 0.5  # the paper counts an affordance correct when each area overlaps its part this well


def labels_from_json(doc: dict) -> tuple[np.ndarray, list[str]]:
    """The sim's part labels (height x width uint16; 0: no part) and their legend ("<id>/<part>")."""
    raw = zlib.decompress(base64.b64decode(doc["labels"]))
    labels = np.frombuffer(raw, dtype="<u2").reshape(doc["height"], doc["width"])
    return labels, list(doc["legend"])


def mask_in_image(mask_msg, box, width: int, height: int) -> np.ndarray:
    """A mono8 mask the size of `box` (sensor_msgs/RegionOfInterest) placed in a width x height image."""
    h, w, step = int(mask_msg.height), int(mask_msg.width), int(mask_msg.step)
    if mask_msg.encoding != "mono8" or h != int(box.height) or w != int(box.width):
        raise ValueError(f"a {w}x{h} {mask_msg.encoding} mask for a {box.width}x{box.height} box")
    m = np.frombuffer(bytes(mask_msg.data), dtype=np.uint8).reshape(h, step)[:, :w] > 127
    out = np.zeros((height, width), dtype=bool)
    x, y = int(box.x_offset), int(box.y_offset)
    out[y:y + h, x:x + w] = m[: max(0, height - y), : max(0, width - x)]
    return out


def iou(a: np.ndarray, b: np.ndarray) -> float:
    union = int(np.count_nonzero(a | b))
    return int(np.count_nonzero(a & b)) / union if union else 0.0


def judge_parts(seg, labels: np.ndarray, legend: list[str]) -> dict:
    """The object the predicted areas lie on (the instance with most of their pixels), and the IoU
    of each predicted area with that object's true part: graspable with its `grasp` part,
    functional with its part named by the task's affordance (none on an object without it)."""
    height, width = labels.shape
    graspable = mask_in_image(seg.graspable_mask, seg.box, width, height)
    functional = mask_in_image(seg.functional_mask, seg.box, width, height)
    owner = np.array([""] + [name.split("/")[0] for name in legend])
    under = owner[labels[graspable | functional]]
    under = under[under != ""]
    if under.size == 0:
        return {"chosen": None, "iou_grasp": 0.0, "iou_functional": 0.0}
    ids, counts = np.unique(under, return_counts=True)
    chosen = str(ids[int(np.argmax(counts))])

    def part(name: str) -> np.ndarray:
        k = legend.index(f"{chosen}/{name}") + 1 if f"{chosen}/{name}" in legend else -1
        return labels == k

    return {"chosen": chosen, "iou_grasp": round(iou(graspable, part("grasp")), 3),
            "iou_functional": round(iou(functional, part(seg.affordance)), 3)}


def overlay(seg, labels: np.ndarray, legend: list[str], chosen: str | None, path: Path) -> None:
    """A PNG of the judge's view, cropped around the object: its true graspable part dark green,
    its true functional part dark blue, other objects grey; the predicted graspable area drawn
    light green over them and the predicted functional area red (each at half strength)."""
    from PIL import Image

    height, width = labels.shape
    img = np.zeros((height, width, 3), dtype=np.float32)
    img[labels > 0] = (70, 70, 70)
    for k, name in enumerate(legend, start=1):
        inst, part = name.split("/", 1)
        if inst == chosen:
            img[labels == k] = (0, 110, 0) if part == "grasp" else (0, 60, 170) if part == seg.affordance \
                else (110, 110, 110)
    for mask, colour in ((mask_in_image(seg.graspable_mask, seg.box, width, height), (120, 255, 120)),
                         (mask_in_image(seg.functional_mask, seg.box, width, height), (255, 60, 60))):
        img[mask] = 0.5 * img[mask] + 0.5 * np.asarray(colour, dtype=np.float32)
    b = seg.box
    x0, y0 = max(0, int(b.x_offset) - 20), max(0, int(b.y_offset) - 20)
    x1, y1 = min(width, int(b.x_offset + b.width) + 20), min(height, int(b.y_offset + b.height) + 20)
    crop = Image.fromarray(img[y0:y1, x0:x1].astype(np.uint8))
    crop.resize((crop.width * 3, crop.height * 3), Image.NEAREST).save(path)


def first_segmentation(bag_dir: Path):
    """The first AffordanceSegmentation in a bag recorded by `affgrasp_bag record`, or None."""
    from mcap_ros2.reader import read_ros2_messages

    for f in sorted(Path(bag_dir).glob("*.mcap")):
        for m in read_ros2_messages(str(f)):
            return m.ros_msg
    return None
