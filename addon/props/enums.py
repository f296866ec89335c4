"""Enum items used by more than one property group, and their codes in the core."""

# The NMF model-order rules (thesis 3.4) -> the core's rule names (analysis.nmf).
NMF_RULE_ITEMS = [
    ("SLOPE", "Slope change", "Sharpest change in slope of the r^2-vs-N curve (thesis)"),
    ("VAF", "VAF threshold", "Smallest N with VAF >= the threshold (90 % unless set)"),
    ("LINEAR_MSE", "Linear fit MSE", "Smallest N whose linear fit of the curve to D has MSE < 1e-4"),
]
NMF_RULE_CODES = {"SLOPE": "slope", "VAF": "vaf", "LINEAR_MSE": "mse"}
