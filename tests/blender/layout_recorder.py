"""A stand-in for ``bpy.types.UILayout`` that records draw() calls and checks them.

Every ``prop(data, name)`` must name a property that exists on ``data`` (an RNA property in
``bl_rna.properties``, or an ID property for ``'["name"]'``), every ``operator(idname)`` a
registered operator (and attributes set on its returned properties must exist on it), every
``template_list`` a registered UIList and existing collection / index properties. A check
that fails raises AssertionError naming the panel's call, so a misspelt name fails a test.
"""

import bpy

_CONTAINERS = ("row", "column", "box", "split", "grid_flow", "column_flow", "panel", "menu_pie")


def _has_prop(data, name):
    if name.startswith('["') and name.endswith('"]'):
        return hasattr(data, "keys") and name[2:-2] in data.keys()
    rna = getattr(data, "bl_rna", None)
    return rna is not None and name in rna.properties


def _operator_rna(idname):
    module, _, op = idname.partition(".")
    try:
        return getattr(getattr(bpy.ops, module), op).get_rna_type()
    except (AttributeError, KeyError):
        return None


class OperatorProps:
    """What ``layout.operator`` returns: setting an unknown property fails."""

    def __init__(self, idname, rna):
        object.__setattr__(self, "_idname", idname)
        object.__setattr__(self, "_rna", rna)

    def __setattr__(self, name, value):
        assert name in self._rna.properties, f"operator {self._idname} has no property {name!r}"
        object.__setattr__(self, name, value)


class LayoutRecorder:
    def __init__(self, calls=None):
        self.calls = [] if calls is None else calls
        self.enabled = True
        self.active = True
        self.alert = False
        self.scale_x = self.scale_y = 1.0
        self.use_property_split = False
        self.use_property_decorate = True
        self.alignment = "EXPAND"
        self.operator_context = "INVOKE_DEFAULT"

    # containers return a recorder sharing the call list
    def __getattr__(self, name):
        if name in _CONTAINERS:
            def container(*args, **kw):
                self.calls.append((name, args, kw))
                return LayoutRecorder(self.calls)
            return container
        raise AttributeError(f"UILayout stand-in has no {name!r} (add it to the recorder if real)")

    def prop(self, data, property, **kw):
        assert data is not None, f"prop({property!r}) on None"
        assert _has_prop(data, property), f"{type(data).__name__} has no property {property!r}"
        self.calls.append(("prop", (data, property), kw))

    def prop_search(self, data, property, search_data, search_property, **kw):
        assert _has_prop(data, property), f"{type(data).__name__} has no property {property!r}"
        assert _has_prop(search_data, search_property), f"no collection {search_property!r}"
        self.calls.append(("prop_search", (data, property), kw))

    def operator(self, operator, **kw):
        rna = _operator_rna(operator)
        assert rna is not None, f"operator {operator!r} is not registered"
        self.calls.append(("operator", (operator,), kw))
        return OperatorProps(operator, rna)

    def label(self, **kw):
        self.calls.append(("label", (), kw))

    def separator(self, **kw):
        self.calls.append(("separator", (), kw))

    def template_icon(self, icon_value=0, scale=1.0):
        assert isinstance(icon_value, int), "template_icon needs an int icon_value"
        self.calls.append(("template_icon", (icon_value,), {"scale": scale}))

    def template_list(self, listtype_name, list_id, dataptr, propname, active_dataptr,
                      active_propname, **kw):
        assert hasattr(bpy.types, listtype_name), f"UIList {listtype_name!r} is not registered"
        assert _has_prop(dataptr, propname), f"no collection {propname!r}"
        assert _has_prop(active_dataptr, active_propname), f"no index property {active_propname!r}"
        self.calls.append(("template_list", (listtype_name, dataptr, propname), kw))

    # queries used by tests
    def names(self, kind):
        return [c[1][-1] if kind == "prop" else c[1][0] for c in self.calls if c[0] == kind]


class _Self:
    """The ``self`` of a draw call: the recorder as ``layout``; the class's other methods and
    attributes (e.g. a panel base class's ``draw_panel``) bound to this stand-in."""

    def __init__(self, layout, cls=None):
        self.layout = layout
        self._cls = cls

    def __getattr__(self, name):
        if name.startswith("__") or self._cls is None:
            raise AttributeError(name)
        value = getattr(self._cls, name)
        return value.__get__(self) if callable(value) and hasattr(value, "__get__") else value


def draw_panel(panel_cls, context=None):
    """Run ``panel_cls.draw`` against a recorder; returns the recorder."""
    rec = LayoutRecorder()
    panel_cls.draw(_Self(rec, panel_cls), context or bpy.context)
    return rec


def draw_list_items(list_cls, data, propname, context=None):
    """Run a UIList's draw_item for each item of ``data.propname``; returns the recorder."""
    rec = LayoutRecorder()
    ui = _Self(rec, list_cls)
    for index, item in enumerate(getattr(data, propname)):
        list_cls.draw_item(ui, context or bpy.context, rec, data, item, 0, data, "", index)
    return rec
