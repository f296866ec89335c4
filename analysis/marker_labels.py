"""Marker labels with subject prefixes (bpy-free).

Exporters prefix marker labels with the subject or skeleton: Vicon ``Daphnee:RSHO``, OptiTrack
Motive ``Skeleton_001_C7`` or ``Skeleton 001:C7``. Labels are *shown* with their prefix and
*matched* without it: :func:`bare` strips a ``name:`` or ``Skeleton_001_`` prefix, and :func:`bare_labels` also the
prefix that all labels of a file share (at least 3 characters, ending in ``_``, ``:``, ``-``,
``.`` or a space). :func:`find` matches a wanted name exactly first, then by its bare form,
case-insensitively; a name matching two labels is ambiguous (None, the caller says so).
"""

import os
import re

_SEPARATORS = "_:-. "
# A per-label skeleton prefix: a word, a number, a separator (``Skeleton_001_``, ``Skeleton 002:``).
_SKELETON = re.compile(r"^[A-Za-z][A-Za-z]*[_ ]\d+[_:]\s*(?=\S)")


def bare(label):
    """The label without a ``subject:`` or ``Skeleton_001_`` prefix."""
    s = str(label).strip()
    if ":" in s and s.rsplit(":", 1)[-1].strip():
        return s.rsplit(":", 1)[-1].strip()
    return _SKELETON.sub("", s)


def common_prefix(labels):
    """The prefix every label shares, cut after its last separator ('' when none or too short)."""
    labels = [str(lab).strip() for lab in labels if str(lab).strip()]
    if len(labels) < 2:
        return ""
    prefix = os.path.commonprefix(labels)
    cut = max(prefix.rfind(c) for c in _SEPARATORS)
    prefix = prefix[:cut + 1] if cut >= 0 else ""
    if len(prefix) < 3 or any(len(lab) <= len(prefix) for lab in labels):
        return ""
    return prefix


def bare_labels(labels):
    """Each label without its subject prefix (a shared prefix, then a ``name:`` prefix)."""
    prefix = common_prefix(labels)
    out = []
    for lab in labels:
        s = str(lab).strip()
        if prefix and s.startswith(prefix):
            s = s[len(prefix):]
        out.append(bare(s))
    return out


def find(labels, name):
    """Index of the label named ``name`` (exact, then without prefixes), or None."""
    want = str(name).strip().lower()
    exact = [i for i, lab in enumerate(labels) if str(lab).strip().lower() == want]
    if len(exact) == 1:
        return exact[0]
    hits = [i for i, lab in enumerate(bare_labels(labels)) if lab.lower() == want]
    return hits[0] if len(hits) == 1 else None
