"""bpy-free analysis core: recordings, the EMG chain, NMF synergies, study statistics."""
