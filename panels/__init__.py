"""Sidebar panels (3D View > Synergist): one module per panel."""
