"""The Foxglove layout of a run log: which panels show which topics (testbed/logs/run_log.py).

Panels are described with foxglove-sdk's typed layout classes (``foxglove.layouts``: the
field names of every panel's configuration come from the SDK, not from guesswork) and
written in the layout file format of the Foxglove app, the one its "Layouts > Import from
file..." reads and its "Export..." writes: ``configById`` (panel id "<Type>!<name>" ->
panel configuration, the title in ``foxglovePanelTitle``), ``layout`` (the tree of splits:
``{direction, first, second, splitPercentage}``, leaves are panel ids; tabs are panels of
type ``Tab`` holding their own trees), ``globalVariables``, ``userNodes`` and
``playbackConfig``. The SDK's own JSON (``Layout.to_json()``, a ``version``/``content``
document for notebooks) is converted here; :func:`sdk_layout` gives it unconverted.

The layout:

* left: the 3D panel in frame ``world`` (map and hulls on /scene/map, each vessel's plan,
  reference and prediction on /<vessel>/plan; a grid on the water), the camera over the map;
  below it the events (/events, a Log panel);
* right, one tab per vessel: position error and guidance error (/<vessel>/error: the terms
  of the KPIs eq. 33-34 per control instant), heading with its reference (and the EKF's
  estimate with sensors on), surge/sway/yaw rate, the four thrusts commanded and produced;
  a tab of solver times per vessel and component; a tab with the KPIs (/kpis, written at
  the end of the run: always in the layout, so that a layout written early, for a live
  view, already has it).
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping, Sequence
from typing import Any

from testbed.logs.run_log import WORLD_FRAME
from testbed.plant import frames

__all__ = ["layout_for_topics", "sdk_layout", "layout_topics", "to_app_layout"]

_COLORS = ("#4e79a7", "#f28e2b", "#59a14f", "#e15759", "#76b7b2", "#edc948", "#b07aa1", "#ff9da7")

# foxglove.layouts panel types -> the panel type ids the app uses in configById (the Log
# panel keeps its legacy id "RosOut", the 3D panel is "3D")
_APP_PANEL_TYPE = {"ThreeDee": "3D", "Log": "RosOut"}


def _vessels(topics: Mapping[str, str]) -> list[str]:
    out = []
    for t, schema in topics.items():
        m = re.fullmatch(r"/(.+)/state", t)
        if m and schema == "testbed.VesselState":
            out.append(m.group(1))
    return out


def _components(topics: Mapping[str, str], vessel: str) -> list[str]:
    pre = f"/{vessel}/solver/"
    return [t[len(pre):] for t, s in topics.items() if t.startswith(pre) and s == "testbed.SolverDiagnostics"]


def sdk_layout(topics: Mapping[str, str], bounds_ned: Sequence[float] | None = None):
    """The layout as a ``foxglove.layouts.Layout`` for the channels ``topics`` (topic ->
    schema name, as :attr:`RunLog.topics` or a log's channels give them). ``bounds_ned``:
    (x_min, y_min, x_max, y_max) of the map, NED [m], to aim the 3D camera."""
    import foxglove.layouts as fl

    vessels = _vessels(topics)

    def series(path, label, i, dashed=False):
        return fl.PlotSeries(value=path, label=label, enabled=True, color=_COLORS[i % len(_COLORS)],
                             timestamp_method="receiveTime", line_style="dashed" if dashed else None)

    def plot(title, paths, y_label):
        return fl.PlotPanel(title=title, config=fl.PlotConfig(
            paths=paths, show_legend=True, legend_display="floating", show_x_axis_labels=True,
            show_y_axis_labels=True, is_synced=True, x_axis_val="timestamp", y_axis_label=y_label))

    def column(panels):
        return fl.SplitContainer(direction="column", items=[fl.SplitItem(content=p) for p in panels])

    # 3D panel over the map, in the NWU frame "world"
    if bounds_ned is not None and all(math.isfinite(b) for b in bounds_ned):
        x0, y0, x1, y1 = (float(b) for b in bounds_ned)
    else:
        x0, y0, x1, y1 = -20.0, -20.0, 20.0, 20.0
    cx, cy = frames.ned_to_world_xy([[0.5 * (x0 + x1), 0.5 * (y0 + y1)]])[0]
    extent = max(x1 - x0, y1 - y0, 10.0)
    grid = float(10 * math.ceil(1.2 * extent / 10))
    scene_topics = {"/scene/map": fl.BaseRendererSceneUpdateTopicSettings(visible=True)}
    for v in vessels:
        if topics.get(f"/{v}/plan") == "foxglove.SceneUpdate":
            scene_topics[f"/{v}/plan"] = fl.BaseRendererSceneUpdateTopicSettings(visible=True)
    three_d = fl.ThreeDeePanel(title="scene (world frame, NWU)", config=fl.ThreeDeeConfig(
        follow_tf=WORLD_FRAME, fixed_frame=WORLD_FRAME, follow_mode="follow-none",
        camera_state=fl.ThreeDeeCameraState(distance=round(1.3 * extent, 3), perspective=True, phi=35.0,
                                            theta_offset=0.0, target_offset=(round(float(cx), 3),
                                                                             round(float(cy), 3), 0.0)),
        topics=scene_topics,
        layers={"grid": fl.BaseRendererGridLayerSettings(
            visible=True, instance_id="grid", label="water grid (10 m)", frame_id=WORLD_FRAME, size=grid,
            divisions=int(grid // 10), position=(round(float(cx), 3), round(float(cy), 3), 0.0))},
    ))
    events = fl.LogPanel(title="events", config=fl.LogConfig(topic_to_render="/events", min_log_level=1))

    tabs = []
    for v in vessels:
        err = [series(f"/{v}/error.position_error", "position error p - p_d(k|k-1) [m]", 0),
               series(f"/{v}/error.guidance_error", "guidance error p_d - p~ [m]", 1)]
        heading = [series(f"/{v}/state.psi", "psi [rad]", 0),
                   series(f"/{v}/error.heading_reference", "psi_d(k|k-1) [rad]", 1, dashed=True)]
        if topics.get(f"/{v}/estimate") == "testbed.Estimate":
            err.append(series(f"/{v}/estimate.position_sigma", "EKF position sigma [m]", 2, dashed=True))
            err.append(series(f"/{v}/estimate.own_margin", "planner's own margin [m]", 3, dashed=True))
            heading.append(series(f"/{v}/estimate.psi", "EKF psi [rad]", 2, dashed=True))
        speeds = [series(f"/{v}/state.u", "u surge [m/s]", 0), series(f"/{v}/state.v", "v sway [m/s]", 1),
                  series(f"/{v}/state.r", "r yaw rate [rad/s]", 2)]
        thrust = [series(f"/{v}/thrust.u{i}", f"u{i} commanded [N]", i - 1) for i in range(1, 5)]
        if topics.get(f"/{v}/thrust_applied") == "testbed.ThrustApplied":
            thrust += [series(f"/{v}/thrust_applied.u{i}", f"u{i} produced [N]", i - 1, dashed=True)
                       for i in range(1, 5)]
        panels = []
        if topics.get(f"/{v}/error") == "testbed.TrackingError":
            panels.append(plot(f"{v}: position error", err, "m"))
        panels += [plot(f"{v}: heading", heading, "rad"), plot(f"{v}: speeds", speeds, "m/s, rad/s"),
                   plot(f"{v}: thrust", thrust, "N")]
        tabs.append(fl.TabItem(title=v, content=column(panels)))
    solver_plots = []
    for v in vessels:
        comps = _components(topics, v)
        if comps:
            solver_plots.append(plot(f"{v}: solve time", [series(f"/{v}/solver/{c}.solve_time_ms", f"{c} [ms]", i)
                                                          for i, c in enumerate(comps)], "ms"))
    if solver_plots:
        tabs.append(fl.TabItem(title="solvers", content=column(solver_plots)))
    tabs.append(fl.TabItem(title="KPIs", content=fl.RawMessagesPanel(
        title="KPIs (at the end of the run)", config=fl.RawMessagesConfig(topic_path="/kpis", expansion="all"))))
    left = fl.SplitContainer(direction="column", items=[fl.SplitItem(proportion=3, content=three_d),
                                                        fl.SplitItem(proportion=1, content=events)])
    return fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=3, content=left),
        fl.SplitItem(proportion=2, content=fl.TabContainer(tabs=tabs, selected_tab_index=0))]))


def to_app_layout(sdk_json: Mapping[str, Any]) -> dict:
    """foxglove-sdk layout JSON (``{"version", "content", ...}``) -> the app's layout file
    (``{"configById", "layout", ...}``). Panel ids are ``<Type>!<n><slug>``, numbered in
    tree order, so the same layout gives the same file."""
    config_by_id: dict[str, dict] = {}

    def new_id(kind: str, title: str | None) -> str:
        slug = re.sub(r"[^a-z0-9]+", "_", (title or "").lower()).strip("_")[:24]
        return f"{kind}!{len(config_by_id) + 1}{('_' + slug) if slug else ''}"

    def node(n: Mapping[str, Any]):
        kind = n.get("type")
        if kind == "panel":
            ptype = _APP_PANEL_TYPE.get(n["panelType"], n["panelType"])
            pid = new_id(ptype, n.get("title"))
            cfg = dict(n.get("config") or {})
            if n.get("title"):
                cfg["foxglovePanelTitle"] = n["title"]
            config_by_id[pid] = cfg
            return pid
        if kind == "tabs":
            pid = new_id("Tab", None)
            config_by_id[pid] = {}
            config_by_id[pid] = {"activeTabIdx": int(n.get("selectedTabIndex", 0)),
                                 "tabs": [{"title": t["title"], "layout": node(t["content"])} for t in n["tabs"]]}
            return pid
        if kind == "split":
            items = list(n["items"])
            if not items:
                raise ValueError("empty split")

            def chain(its):
                if len(its) == 1:
                    return node(its[0]["content"])
                p0 = float(its[0].get("proportion", 1))
                total = sum(float(i.get("proportion", 1)) for i in its)
                first = node(its[0]["content"])
                return {"direction": n.get("direction", "row"), "first": first, "second": chain(its[1:]),
                        "splitPercentage": round(100.0 * p0 / total, 6)}

            return chain(items)
        raise ValueError(f"unsupported layout node type {kind!r}")

    tree = node(sdk_json["content"])
    return {"configById": config_by_id, "globalVariables": dict(sdk_json.get("variables") or {}),
            "userNodes": {}, "playbackConfig": {"speed": 1.0}, "layout": tree}


def layout_for_topics(topics: Mapping[str, str], bounds_ned: Sequence[float] | None = None) -> dict:
    """The app's layout file (a JSON-able dict) for a run log with these channels."""
    return to_app_layout(json.loads(sdk_layout(topics, bounds_ned).to_json()))


def _path_topic(path: str) -> str:
    """The topic of a Foxglove message path (``/a/b.field[0]`` -> ``/a/b``)."""
    m = re.match(r"^(/[^.{\[\s]*)", path.strip())
    return m.group(1) if m else path


def layout_topics(layout: Mapping[str, Any]) -> set[str]:
    """Every topic a layout file names (3D topics, plot paths, log, raw-message and table
    panels)."""
    out: set[str] = set()
    for pid, cfg in layout.get("configById", {}).items():
        kind = pid.split("!", 1)[0]
        if kind == "3D":
            out |= set(cfg.get("topics", {}))
        elif kind in ("Plot", "StateTransitions"):
            out |= {_path_topic(p["value"]) for p in cfg.get("paths", []) if p.get("value")}
        elif kind == "RosOut" and cfg.get("topicToRender"):
            out.add(cfg["topicToRender"])
        elif kind in ("RawMessages", "Table") and cfg.get("topicPath"):
            out.add(_path_topic(cfg["topicPath"]))
    return out
