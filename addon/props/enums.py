"""Enum items used by more than one property group, and their codes in the core."""

# The NMF model-order rules (thesis 3.4) -> the core's rule names (analysis.nmf).
NMF_RULE_ITEMS = [
    ("SLOPE", "Slope change", "Sharpest change in slope of the r^2-vs-N curve (thesis)"),
    ("VAF", "VAF threshold", "Smallest N with VAF >= the threshold (90 % unless set)"),
    ("LINEAR_MSE", "Linear fit MSE", "Smallest N whose linear fit of the curve to D has MSE < 1e-4"),
]
NMF_RULE_CODES = {"SLOPE": "slope", "VAF": "vaf", "LINEAR_MSE": "mse"}

# Import Mocap's frame-rate rule and import scale (addon/scene/mocap.py: choose_rate, SCALES).
RATE_MODE_ITEMS = [
    ("AUTO", "Auto", "Adapt the scene rate on an empty scene; keep it (and resample the clip) when the "
                     "scene already plays another Action"),
    ("ADAPT", "Adapt scene rate", "Set the scene frame rate to the mocap rate (one key per sample)"),
    ("RESAMPLE", "Resample", "Keep the scene frame rate and resample the data onto its frames"),
]
IMPORT_SCALE_ITEMS = [
    ("AUTO", "Auto", "BVH / FBX: detect the unit from the skeleton's size (an upper arm of 31 units is cm)"),
    ("1", "1 (metres)", "The file is in metres"),
    ("0.01", "0.01 (centimetres)", "The file is in centimetres"),
    ("0.001", "0.001 (millimetres)", "The file is in millimetres"),
]
