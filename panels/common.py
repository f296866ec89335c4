"""Bits shared by the Synergist panels."""


def draw_status(layout, settings):
    """The running job's status line (empty when idle)."""
    if settings.job_status:
        row = layout.row()
        row.label(text=settings.job_status, icon="INFO")
        if settings.job_progress > 0:
            layout.prop(settings, "job_progress", slider=True)
