"""The default viewer layout of a pfmf recording (see ``recording.observer``).

Left: the reference CCD's colour image with particles, candidate / detected / tracked and
ground-truth boxes on top; below it the registered depth, the colour frame as the features
saw it (white-balanced: ``prepared``) and the probability map(s).
Right: the rig in 3D with the coloured TOF point cloud; the feature weights, likelihood
spread and light level plotted over frames (and, in a second tab, over iterations).
A follow episode (``follow_heads``) adds the "Follow (closed loop)" tab, where it opens:
the room, the target's path and every head's robot in 3D; each head's frame with its box
and the true box; the angles, rate commands, errors and IoU per head over ticks
(``recording.episode``).
"""

from __future__ import annotations

from collections.abc import Sequence

import rerun.blueprint as rrb
from pfmf.experiments.recording.episode import PLOTS, QUANTITIES, camera_path

CCD = "/world/rig/ccd_left"


def _map_views(object_parts: Sequence[str], templates: Sequence[str] = ()
               ) -> rrb.Container | rrb.View:
    """The probability map(s), and the trackers' grey templates (``templates``: object parts
    with one), one tab each; a tracking recording opens on its first template (its maps, if
    any, come only from re-detections)."""
    if not object_parts and not templates:
        return rrb.Spatial2DView(name="Probability map", origin="/maps")
    views = [rrb.Spatial2DView(name=f"P map: {o}", origin=f"/maps/{o}") for o in object_parts]
    views += [rrb.Spatial2DView(name=f"Tracker template: {o}", origin=f"/tracker/{o}")
              for o in templates]
    if len(views) == 1:
        return views[0]
    return rrb.Tabs(*views, active_tab=len(object_parts) if templates else 0)


def follow_layout(heads: Sequence[str], eye=None) -> rrb.Container:
    """The Follow tab of an episode with ``heads`` (names as logged); ``eye``: (position,
    look target) of its 3D view in world metres (None: the viewer's choice)."""
    views = [f"- /{camera_path(h)}/view/**" for h in heads]
    scene = rrb.Spatial3DView(
        name="Room, target path, robot heads", origin="/world",
        contents=["+ $origin/**", f"- {CCD}/**", "- /world/rig/tof/sensor/**",
                  "- /world/rig/ccd_right/**", *views],
        eye_controls=None if eye is None else rrb.EyeControls3D(
            position=eye[0], look_target=eye[1], eye_up=(0.0, 0.0, 1.0)))
    frames = [rrb.Spatial2DView(name=f"{h}: frame, its box, true box",
                                origin=f"/{camera_path(h)}",
                                contents=["+ $origin/view/**"]) for h in heads]

    def series(q: str) -> rrb.TimeSeriesView:
        return rrb.TimeSeriesView(name=QUANTITIES[q][1], origin=f"/{PLOTS}/{q}")

    plots = rrb.Vertical(
        series("error_deg"),
        rrb.Horizontal(series("pan_error_deg"), series("tilt_error_deg")),
        rrb.Horizontal(series("pan_deg"), series("tilt_deg")),
        rrb.Horizontal(series("pan_cmd_deg_s"), series("tilt_cmd_deg_s")),
        rrb.Horizontal(series("pan_rate_deg_s"), series("tilt_rate_deg_s")),
        rrb.Horizontal(
            rrb.TimeSeriesView(name=QUANTITIES["iou"][1], origin=f"/{PLOTS}/iou",
                               axis_y=rrb.ScalarAxis(range=(0.0, 1.05))),
            rrb.TimeSeriesView(name="Light level", origin="/plots/light_level",
                               axis_y=rrb.ScalarAxis(range=(0.0, 1.05)))),
        row_shares=[2, 1, 1, 1, 1, 1])
    left = rrb.Vertical(scene, frames[0] if len(frames) == 1 else rrb.Tabs(*frames),
                        row_shares=[1, 1])
    return rrb.Horizontal(left, plots, column_shares=[1, 1], name="Follow (closed loop)")


def build_blueprint(object_parts: Sequence[str] = (), *, play_state: str | None = None,
                    templates: Sequence[str] = (),
                    follow_heads: Sequence[str] = (), follow_eye=None) -> rrb.Blueprint:
    """The layout; ``object_parts`` are escaped entity-path parts of the queried objects;
    ``play_state``: ``paused``, ``playing`` or ``following`` (None: the viewer's default);
    ``templates``: the parts of the objects whose tracker template was logged;
    ``follow_heads``: the heads of a follow episode (adds the Follow tab, opened first),
    ``follow_eye``: its 3D view's (position, look target), metres."""
    colour = rrb.Spatial2DView(
        name="Colour + particles + boxes", origin=CCD,
        contents=["+ $origin/**", f"- {CCD}/depth", f"- {CCD}/prepared",
                  f"- {CCD}/*/proposals"])
    depth = rrb.Spatial2DView(  # with the extended method's proposals, made from it
        name="Depth (registered TOF)", origin=CCD,
        contents=[f"+ {CCD}/depth", f"+ {CCD}/ground_truth", f"+ {CCD}/*/proposals"])
    prepared = rrb.Spatial2DView(
        name="Colour as the features saw it", origin=CCD,
        contents=[f"+ {CCD}/prepared", f"+ {CCD}/ground_truth"])
    scene = rrb.Spatial3DView(
        name="Rig in 3D", origin="/world",
        contents=["+ $origin/**", f"- {CCD}/depth", f"- {CCD}/prepared",
                  "- /world/rig/tof/sensor/depth", f"- {CCD}/*/particles",
                  f"- {CCD}/*/candidates", f"- {CCD}/*/proposals"])
    unit = rrb.ScalarAxis(range=(0.0, 1.05))
    fit = [rrb.TimeSeriesView(name="Tracker template fit (correlation, per frame)",
                              origin="/plots/template_ncc",
                              axis_y=rrb.ScalarAxis(range=(-0.05, 1.05)))] if templates else []
    per_frame = rrb.Vertical(
        rrb.TimeSeriesView(name="Feature weights (per frame)", origin="/plots/weights",
                           axis_y=unit),
        rrb.TimeSeriesView(name="Likelihood spread (per frame)", origin="/plots/likelihood"),
        *fit,
        rrb.TimeSeriesView(name="Light level", origin="/plots/light_level", axis_y=unit),
        name="Per frame",
    )
    per_iteration = rrb.Vertical(
        rrb.TimeSeriesView(name="Feature weights (per iteration)",
                           origin="/plots/iterations/weights", axis_y=unit),
        rrb.TimeSeriesView(name="Likelihood spread (per iteration)",
                           origin="/plots/iterations/likelihood"),
        rrb.TimeSeriesView(name="Best Bhattacharyya distance",
                           origin="/plots/iterations/distance"),
        name="Per iteration",
    )
    tracker = rrb.Horizontal(
        rrb.Vertical(colour, rrb.Horizontal(depth, prepared,
                                            _map_views(object_parts, templates)),
                     row_shares=[3, 2]),
        rrb.Vertical(scene, rrb.Tabs(per_frame, per_iteration), row_shares=[1, 1]),
        column_shares=[3, 2],
        **({"name": "Detector / tracker"} if follow_heads else {}),
    )
    if follow_heads:
        tracker = rrb.Tabs(follow_layout(follow_heads, follow_eye), tracker, active_tab=0)
    return rrb.Blueprint(
        tracker,
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed", timeline="frame", play_state=play_state),
    )
