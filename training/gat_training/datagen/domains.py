"""The rendering domains: ``train`` (and its wider ``train_dr``, ``train_dr2``), ``aed_sim`` (the
held-out, cross-domain evaluation set) and ``aed_sim_2`` (a second one, frozen; below).

AED-sim differs from training on purpose, in the spirit of the paper's cross-domain AED:
- objects: only variant 2 of each of the 12 tools (training sees variants 0 and 1 only), and
  instance seeds from a disjoint range (each seed jitters lengths and colours);
- textures: speckle, edge and cross patterns and stripes that training never renders (training:
  flat, gradient, checker, wood grain and value noise);
- colours: a different palette (saturated and pastel hues, dark metals; training: library colours,
  near-greys and random hues within a narrower saturation range);
- lighting: tinted lights, a wider intensity range and cast shadows (training: white lights, no
  shadows, like the cell camera);
- camera distance: 0.85-1.2 m (training: 0.40-0.85 m), so crops are smaller in native pixels and
  blurrier once resized to 224; a slightly wider elevation range.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

# Cell camera intrinsics (sim_bridge.model_builder.ModelConfig: 640x480, fovy 58 deg): the focal
# length in pixels decides how many native pixels a crop has at a given distance.
CELL_FOCAL_PX = 240.0 / 0.5543090514527688  # (h / 2) / tan(29 deg) = 432.96


@dataclass(frozen=True)
class Domain:
    name: str
    variants: tuple[int, ...]
    instance_seed_range: tuple[int, int]
    object_textures: tuple[str, ...]  # kinds from datagen.textures
    table_textures: tuple[str, ...]
    palette: str  # "train" | "shift"
    p_library_colours: float  # keep the object library's own colours for a part
    p_metal_functional: float  # functional part rendered as bare metal
    light_tint: float  # max per-channel deviation of light colour from white
    light_intensity: tuple[float, float]
    headlight: tuple[float, float]
    p_shadows: float
    distance: tuple[float, float]  # camera distance to the object centre, m
    elevation_deg: tuple[float, float]
    margin: tuple[float, float]  # crop margin around the projected object box (fraction)
    centre_jitter: float  # crop centre offset, fraction of the object's half size
    n_clutter: tuple[int, int]
    p_occluder: float
    views_per_scene: int
    render_size: int = 256
    min_native_px: int = 40
    light_scheme: str = "random"  # "random" lights, or "warm_cool": a warm key light and cool fills
    extra: dict = field(default_factory=dict)


TRAIN = Domain(
    name="train",
    variants=(0, 1),
    instance_seed_range=(1, 1_000_000),
    object_textures=("flat", "flat", "gradient", "checker", "wood", "noise"),
    table_textures=("flat", "checker", "wood", "noise", "gradient"),
    palette="train",
    p_library_colours=0.3,
    p_metal_functional=0.6,
    light_tint=0.0,
    light_intensity=(0.35, 0.8),
    headlight=(0.15, 0.45),
    p_shadows=0.0,
    distance=(0.40, 0.85),
    elevation_deg=(40.0, 90.0),
    margin=(0.05, 0.35),
    centre_jitter=0.15,
    n_clutter=(0, 4),
    p_occluder=0.3,
    views_per_scene=8,
)

AED_SIM = Domain(
    name="aed_sim",
    variants=(2,),
    instance_seed_range=(2_000_000, 3_000_000),
    object_textures=("flat", "speckle", "edge", "cross", "stripes"),
    table_textures=("speckle", "stripes", "edge", "flat"),
    palette="shift",
    p_library_colours=0.2,
    p_metal_functional=0.5,
    light_tint=0.25,
    light_intensity=(0.25, 1.0),
    headlight=(0.1, 0.5),
    p_shadows=0.5,
    distance=(0.85, 1.2),
    elevation_deg=(35.0, 90.0),
    margin=(0.10, 0.25),
    centre_jitter=0.1,
    n_clutter=(1, 5),
    p_occluder=0.3,
    views_per_scene=4,
)

# The training domain with wider texture randomisation: v2's analysis found AED-sim's textured tables
# marked as affordances (22.5 % of the foreground's pixel count, 7.3 % on the training domain). The
# same objects, colours, lights and cameras as TRAIN; objects and tables also draw sharp-edged and
# fine textures (camo, voronoi, marble, grain, rings) that are none of AED-sim's kinds.
TRAIN_DR = dataclasses.replace(
    TRAIN,
    name="train_dr",
    object_textures=TRAIN.object_textures + ("camo", "voronoi", "marble", "grain", "rings"),
    table_textures=TRAIN.table_textures + ("camo", "voronoi", "marble", "grain", "rings"),
)

# train_dr with four more kinds (blotches, scratches, diamonds, plasma), none of AED-sim's either.
_DR2 = ("blotches", "scratches", "diamonds", "plasma")
TRAIN_DR2 = dataclasses.replace(
    TRAIN_DR,
    name="train_dr2",
    object_textures=TRAIN_DR.object_textures + _DR2,
    table_textures=TRAIN_DR.table_textures + _DR2,
)

# AED-sim-2: a second held-out set, made once and frozen (its hashes: training/results/aed_sim_2.json),
# evaluated only at the end of a piece of work and never used to choose a model, tau or an
# augmentation. Everything it renders is new to training and to AED-sim alike:
# - objects: variant 3 of each tool, which no other domain renders, and instance seeds 4M-5M;
# - textures: dots, hexagons, waves and plaid, on objects and tables (none of the other domains');
# - colours: the "earth" palette (browns, ochres, olives, slate; brass and copper metals);
# - lighting: a warm key light low over the table and cool fills from the other side, shadows on
#   most views ("warm_cool");
# - camera: 0.55-1.0 m, between the two, elevation 30-85 degrees; more clutter.
AED_SIM_2 = Domain(
    name="aed_sim_2",
    variants=(3,),
    instance_seed_range=(4_000_000, 5_000_000),
    object_textures=("flat", "dots", "hexagons", "waves", "plaid"),
    table_textures=("dots", "hexagons", "waves", "plaid"),
    palette="earth",
    p_library_colours=0.2,
    p_metal_functional=0.5,
    light_tint=0.1,
    light_intensity=(0.3, 0.9),
    headlight=(0.1, 0.35),
    p_shadows=0.7,
    distance=(0.55, 1.0),
    elevation_deg=(30.0, 85.0),
    margin=(0.08, 0.3),
    centre_jitter=0.12,
    n_clutter=(2, 6),
    p_occluder=0.35,
    views_per_scene=4,
    light_scheme="warm_cool",
)

DOMAINS = {d.name: d for d in (TRAIN, TRAIN_DR, TRAIN_DR2, AED_SIM, AED_SIM_2)}


def get_domain(name: str) -> Domain:
    try:
        return DOMAINS[name]
    except KeyError:
        raise ValueError(f"unknown domain {name!r} (known: {', '.join(DOMAINS)})") from None
