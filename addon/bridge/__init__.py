"""Blender datablock bridges: Actions, F-curves and drivers (``fcurves``) across 4.2 legacy and
4.4+ slotted Actions, and packed preview images (``previews``). No Synergist logic here."""
