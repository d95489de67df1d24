#!/usr/bin/env python3
"""Writes the shipped viewer layouts, one per stage: bedload-mpt.json and
bedload-spt.json (Lichtblick / Foxglove layout JSON, Layouts -> Import).

    python3 viewer/make_layouts.py      # rewrites viewer/bedload-*.json

Panels: a 3D panel framing the bed from the side (x streamwise, z up, the
whole paper-size domain in view), plots of three grains' heights and
streamwise velocities, plots of the bed-contact and collision events, the
state as a table, and Data Source Info (the topics the viewer decoded).
Panel ids are stable: tests/suite/viewer.rs reads the panels by id.
"""
import json
import pathlib

HERE = pathlib.Path(__file__).resolve().parent
COLOURS = ["#e6194b", "#3cb44b", "#4363d8"]


def plot(title, paths, lines=True):
    return {
        "paths": [
            {"value": p, "enabled": True, "timestampMethod": "receiveTime",
             "color": COLOURS[i % len(COLOURS)], **({} if lines else {"showLine": False})}
            for i, p in enumerate(paths)
        ],
        "showXAxisLabels": True,
        "showYAxisLabels": True,
        "showLegend": True,
        "legendDisplay": "left",
        "showPlotValuesInLegend": True,
        "isSynced": True,
        "xAxisVal": "timestamp",
        "sidebarDimension": 240,
        "foxglovePanelTitle": title,
    }


def layout(stage):
    s = f"/{stage}"
    grains = [0] if stage == "spt" else [0, 1, 2]
    events = [f"{s}/bed.y", f"{s}/bed.v_out"]
    if stage == "mpt":
        events.append(f"{s}/collision.yi")
    config = {
        "3D!scene": {
            "followTf": "world",
            "followMode": "follow-none",
            "cameraState": {
                # from the side (phi 90: horizontal, looking along +y, x to the
                # right, z up), a narrow field of view so that it is nearly
                # orthographic (the 2-D mode of the panel looks from above),
                # centred on the middle of the paper's 0.2 m domain, 14 mm up
                "distance": 0.3,
                "perspective": True,
                "phi": 90,
                "thetaOffset": 0,
                "target": [0, 0, 0],
                "targetOffset": [0.1, 0, 0.014],
                "targetOrientation": [0, 0, 0, 1],
                "fovy": 15,
                "near": 0.01,
                "far": 10,
            },
            "scene": {"backgroundColor": "#ffffff", "enableStats": False},
            "transforms": {"frame:world": {"visible": False}},
            "layers": {},
            "topics": {f"{s}/scene/bed": {"visible": True},
                       f"{s}/scene/particles": {"visible": True}},
            "foxglovePanelTitle": f"{stage.upper()}: grains (orange) over the bed (grey), side view",
        },
        "Plot!heights": plot(f"grain heights y (m), {s}/state",
                             [f"{s}/state.y[{i}]" for i in grains]),
        "Plot!velocities": plot(f"grain velocities u (m/s), {s}/state",
                                [f"{s}/state.u[{i}]" for i in grains]),
        "Plot!events": plot("events: " + ", ".join(events), events, lines=False),
        "Table!state": {"topicPath": f"{s}/state", "foxglovePanelTitle": f"{s}/state"},
        "RawMessages!state": {"topicPath": f"{s}/state", "diffEnabled": False,
                              "diffMethod": "custom", "diffTopicPath": "",
                              "showFullMessageForDiff": False, "expansion": "all"},
        "SourceInfo!info": {},
    }
    return {
        "configById": config,
        "globalVariables": {},
        "userNodes": {},
        "playbackConfig": {"speed": 1.0},
        "layout": {
            "direction": "row",
            "splitPercentage": 60,
            "first": {
                "direction": "column",
                "splitPercentage": 40,
                "first": "3D!scene",
                "second": {
                    "direction": "column",
                    "splitPercentage": 33,
                    "first": "Plot!heights",
                    "second": {"direction": "column", "splitPercentage": 50,
                               "first": "Plot!velocities", "second": "Plot!events"},
                },
            },
            "second": {"direction": "column", "splitPercentage": 25,
                       "first": "Table!state",
                       "second": {"direction": "column", "splitPercentage": 60,
                                  "first": "RawMessages!state", "second": "SourceInfo!info"}},
        },
    }


if __name__ == "__main__":
    for stage in ("mpt", "spt"):
        path = HERE / f"bedload-{stage}.json"
        path.write_text(json.dumps(layout(stage), indent=1) + "\n")
        print(path)
