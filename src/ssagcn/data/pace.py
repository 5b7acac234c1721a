"""How fast people walk, as a check of what tracks are in: tracks in other units (pixels,
millimetres, feet, GPS degrees) or at another frame rate (a video tracker's frames read as 0.4 s
steps) show as a pace no walker has. :func:`speed_note` and :func:`frame_rate_note` judge one scene
(``Predictor.predict``, a stream's first forecast); :func:`dataset_pace_note` judges the windows of a
dataset's files (their loader warns)."""

from __future__ import annotations

import numpy as np

from ssagcn.config import DataConfig

#: a median speed (m/s) over a scene's pedestrians beyond a sprint: tracks given to a metres model
#: without ``units`` that move faster are most likely in pixels (a note says so)
MAX_MEDIAN_SPEED = 10.0
#: a median speed (m/s) beyond a brisk walk (people walk at about 1.3 m/s): tracks of at least
#: :data:`BRISK_CROWD` pedestrians given to a metres model without ``units`` that move faster may be
#: in feet (a softer note says so). Real ETH/UCY windows reach 3.37 m/s, mostly one runner alone
#: (biwi_eth: 11 of 364 windows above 3.0, 9 of them one pedestrian; re-check 9)
BRISK_MEDIAN_SPEED = 3.4
#: see :data:`BRISK_MEDIAN_SPEED`: one or two fast people are runners, not a unit
BRISK_CROWD = 3
#: the speed (m/s) the fastest of a scene's pedestrians stays below when a video tracker's frames
#: (1/25 or 1/30 s apart) are read as model steps of 0.4 s: walkers then seem to crawl, at a tenth
#: of their pace. Frames 1 apart given to a metres model without ``fps`` whose fastest pedestrian is
#: slower get a note. In the ETH/UCY recordings, read at their true rate, the fastest pedestrian of
#: an 8-step window is slower in 0-10 % of windows (people standing), whose frames are 6 or 10 apart.
CRAWL_SPEED = 0.4
#: the speed (units/s) the fastest of a scene's pedestrians stays below when its positions are
#: degrees of latitude and longitude (a walker moves about 1e-5 degrees a second, a runner 5e-5):
#: tracks given to a metres model without ``units`` that lie within +-180 and move (but no faster)
#: get a note. People standing in metres jitter faster than this (0.001-0.01 m/s on ETH/UCY)
DEGREE_SPEED = 1e-3
#: ... and that all lie within this many units of each other (0.05 degrees: 5 km; a crowd standing in
#: metres spans more: 20 of 2,921 ETH/UCY windows met the speed and range alone, people standing)
DEGREE_SPAN = 0.05

#: a dataset's pace is judged by the 90th percentile of its windows' pedestrian speeds (m/s), which
#: standing crowds do not pull down: ETH/UCY's phases give 1.08-2.39 m/s (eth's test camera the most)
DATASET_QUANTILE = 90
#: beyond this the files are most likely in pixels, millimetres or centimetres
DATASET_MAX_SPEED = 15.0
#: beyond this (and up to the above) they may be in feet (ETH/UCY in feet: 3.5-7.8)
DATASET_BRISK_SPEED = 3.0
#: below this a recording's frame steps are most likely not the time step the folder declares (a
#: 25 fps recording declared at 2.5 fps: 0.11-0.24 on ETH/UCY), or GPS degrees below :data:`DEGREE_SPEED`
DATASET_CRAWL_SPEED = 0.4


def speeds(obs: np.ndarray, time_step: float) -> np.ndarray:
    """Each pedestrian's mean step length per second over ``obs`` (n, T, 2) at ``time_step`` s a step."""
    return np.linalg.norm(np.diff(obs, axis=1), axis=-1).mean(1) / time_step


def dataset_pace_note(obs: np.ndarray, data: DataConfig, where: str) -> str:
    """A warning's text where the observed tracks ``obs`` (n, T, 2) of a metres dataset's windows
    (``where`` names them) move at no walker's pace at the declared time step: faster than
    :data:`DATASET_MAX_SPEED` or :data:`DATASET_BRISK_SPEED`, or slower than
    :data:`DATASET_CRAWL_SPEED`, by the :data:`DATASET_QUANTILE` th percentile; else ""."""
    if data.units != "m" or not len(obs):
        return ""
    pace = float(np.percentile(speeds(obs, data.time_step), DATASET_QUANTILE))
    seen = f"{where}: the faster pedestrians (the {DATASET_QUANTILE}th percentile) move {pace:.3g} units/s"
    if pace > DATASET_MAX_SPEED:
        return (f"{seen}, beyond any walking pace in metres: if the files are in pixels, say units: px (with "
                "pixels_per_metre) in dataset.yaml, or convert millimetres or centimetres to metres")
    if pace > DATASET_BRISK_SPEED:
        return (f"{seen}, faster than people walk (about 1.3 m/s): if the files are in feet, convert them to metres "
                "(times 0.3048)")
    if pace < DATASET_CRAWL_SPEED:
        if 0 < pace < DEGREE_SPEED and np.abs(obs).max() <= 180:
            return (f"{seen}, and every position lies within +-180: if the files are degrees of latitude and "
                    "longitude (GPS), project them to metres")
        return (f"{seen}, slower than people walk, read at {data.time_step:g} s per model step: if the frame "
                "numbers count video frames (25 or 30 a second), give their rate as fps: in dataset.yaml")
    return ""


def frame_rate_note(obs: np.ndarray, data: DataConfig, step: float,
                    fix: str = "give its frame rate (--fps, fps=) so that the tracks are read every 0.4 s") -> str:
    """A note when frames 1 apart (``step``, no ``fps`` given) of tracks ``obs`` (n, T, 2) given to a
    metres model are likely a video tracker's, read as one model step each: the fastest pedestrian
    moves slower than :data:`CRAWL_SPEED`; else "". ``fix`` ends it. (Frames a fraction apart are
    seconds most likely: ``Predictor.predict`` notes them whatever their pace.)"""
    if data.units != "m" or step != 1 or not len(obs):
        return ""
    fastest = float(speeds(obs, data.time_step).max())
    if fastest >= CRAWL_SPEED:
        return ""
    return (f"the frames are 1 apart and each is read as one model step of {data.time_step:g} s "
            f"({1 / data.time_step:g} a second), at which the fastest pedestrian moves {fastest:.2g} m/s: if a "
            f"video tracker made them (25 or 30 frames a second), {fix}")


#: for a pixel model: a scene whose fastest pedestrian moves slower than this many metres a second
#: at the model's scale (``model.input_scale`` pixels per metre: 3 px/s on SDD) and whose every
#: position lies within :data:`PIXEL_EXTENT` metres' worth of pixels of the origin (100 px on SDD,
#: the corner of an image) is most likely in metres: no SDD window of any phase is both
PIXEL_CRAWL_SPEED = 0.12
PIXEL_EXTENT = 4.0


def speed_note(obs: np.ndarray, data: DataConfig, input_scale: float = 1.0) -> str:
    """A note when a metres model is given tracks ``obs`` (n, T, 2) whose median speed over the
    pedestrians (each its mean step length per second) exceeds :data:`MAX_MEDIAN_SPEED` (pixels,
    millimetres, centimetres) or :data:`BRISK_MEDIAN_SPEED` (feet), or whose fastest pedestrian
    moves, slower than :data:`DEGREE_SPEED`, within +-180 and :data:`DEGREE_SPAN` of each other
    (degrees of latitude and longitude); and
    when a pixel model (``input_scale`` pixels per metre) is given tracks that look like metres
    (:data:`PIXEL_CRAWL_SPEED`, :data:`PIXEL_EXTENT`); else ""."""
    if not len(obs):
        return ""
    if data.units == "px":
        return _metres_note(obs, data, input_scale)
    if data.units != "m":
        return ""
    pace = speeds(obs, data.time_step)
    speed = float(np.median(pace))
    vouch = "units='m' (--units m) says they are metres and drops this note"
    if speed > MAX_MEDIAN_SPEED:
        return (f"the pedestrians move a median {speed:.3g} units/s, beyond any walking pace for this model in "
                "metres: if the tracks are in pixels, millimetres or centimetres, convert them to metres, or for "
                f"pixels use a pixel model (e.g. sdd_goal_rt); {vouch}")
    if speed > BRISK_MEDIAN_SPEED and len(obs) >= BRISK_CROWD:
        return (f"the pedestrians move a median {speed:.3g} units/s, faster than people walk (about 1.3 m/s): if the "
                f"tracks are in feet, convert them to metres (times 0.3048); {vouch}")
    fastest = float(pace.max())
    span = float(np.ptp(obs.reshape(-1, 2), axis=0).max())
    if 0 < fastest < DEGREE_SPEED and np.abs(obs).max() <= 180 and span < DEGREE_SPAN:
        return (f"the fastest pedestrian moves {fastest:.2g} units/s and every position lies within +-180: if the "
                "tracks are degrees of latitude and longitude (GPS), project them to metres (e.g. UTM, or a local "
                f"east-north frame); {vouch}")
    return ""


def _metres_note(obs: np.ndarray, data: DataConfig, input_scale: float) -> str:
    """:func:`speed_note` for a pixel model given tracks ``obs`` that crawl near the origin."""
    fastest = float(speeds(obs, data.time_step).max())
    if not 0 < fastest < PIXEL_CRAWL_SPEED * input_scale or np.abs(obs).max() > PIXEL_EXTENT * input_scale:
        return ""  # nobody moving at all (7 of 8,941 SDD windows re-centred) says nothing
    return (f"the fastest pedestrian moves {fastest:.2g} units/s and every position lies within "
            f"{PIXEL_EXTENT * input_scale:g} of the origin, which in the pixels of this model ({input_scale:g} per "
            "metre) is a crawl in an image's corner: if the tracks are in metres, use a metres model (e.g. eth_ucy), "
            "or convert them to this camera's pixels; units='px' (--units px) says they are pixels and drops this note")
