"""File in, report out: the work behind the verbs and the Blender stages, above ``analysis``
and ``sim`` (bpy-free). ``analysis`` never imports ``sim``; both are imported from here."""
