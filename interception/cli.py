"""The ``interception`` command line.

    interception simulate [options]     one closed-loop episode
    interception table [--seeds N]      the paper's Table I, measured
    interception figures DIR            Fig. 4 and Figs. 6-8 equivalents (PNG and SVG)
    interception pedestrians FILE       every recorded person of an obsmat file (or eth_hotel, ucy_zara01)
    interception sweep --param K=V ...  many episodes over a grid or sample of parameters (batch engine)
    interception regenerate [--check]   rewrite (or check) the generated casadi functions
    interception export c DIR           the controller and its filter as a C99 library
    interception replay BAG             the filter and the controller on a ROS 2 bag's detections
    interception compare [options]      interceptors against each other and the minimum-time oracle

Invalid values exit with status 2 and one line naming the parameter and the
allowed range.
"""

import argparse
import importlib.util
import json
import math
import os
import pathlib
import sys


#: The sensing's models of the person's motion (``EstimationConfig.model``, whose default,
#: chosen by measurement, the commands use: see the book's chapter on people who turn).
PREDICTION_MODELS = ("cv", "ct", "imm", "imm3")


#: What ``--turn-fade`` is (``ControllerConfig.turn_fade``).
TURN_FADE_HELP = ("the rate at which the person's turn is predicted to fade, 1/s, in [0, {high:g}]: the goal is "
                  "predicted with the sensing's turn rate (ct, imm) fading as omega_t exp(-RATE t); 0: the turn "
                  "kept for ever (default: the scenario's controller's)")


def _turn_fade(text):
    """--turn-fade: ``ControllerConfig.turn_fade``, 1/s."""
    from interception.control.controller import MAX_TURN_FADE

    return _number(0.0, high=MAX_TURN_FADE)(text)


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}\n")


def _number(low=None, low_open=False, high=None, what="a finite number"):
    def parse(text):
        try:
            x = float(text)
        except ValueError:
            x = math.nan
        ok = math.isfinite(x)
        ok = ok and (low is None or (x > low if low_open else x >= low))
        ok = ok and (high is None or x <= high)
        if not ok:
            bounds = []
            if low is not None:
                bounds.append(f"{'>' if low_open else '>='} {low:g}")
            if high is not None:
                bounds.append(f"<= {high:g}")
            raise argparse.ArgumentTypeError(f"must be {what} {' and '.join(bounds)}, got {text!r}".replace("  ", " "))
        return x
    return parse


def _whole(text):
    """A whole number >= 0 from ``text``, or None."""
    try:
        n = int(text)
    except ValueError:
        return None
    return n if n >= 0 else None


def _horizon(text):
    n = text if text in ("time-to-go", "continuous") else _whole(text)
    if n is None:
        raise argparse.ArgumentTypeError(f"must be 'time-to-go', 'continuous' or a whole number of samples >= 0, "
                                         f"got {text!r}")
    return n


def _seed(text):
    n = _whole(text)
    if n is None:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 0, got {text!r}")
    return n


def _pose(text):
    parts = text.split(",")
    try:
        pose = [float(p) for p in parts]
    except ValueError:
        pose = []
    if len(pose) != 3 or not all(math.isfinite(x) for x in pose):
        raise argparse.ArgumentTypeError(f"must be three finite numbers X,Y,THETA (m, m, rad), got {text!r}")
    return tuple(pose)


def _window(text):
    parts = text.split(",")
    try:
        t0, t1 = (float(p) for p in parts)
    except ValueError:
        t0 = t1 = math.nan
    if not (math.isfinite(t0) and math.isfinite(t1) and 0 <= t0 < t1):
        raise argparse.ArgumentTypeError(f"must be two times T0,T1 in s with 0 <= T0 < T1, got {text!r}")
    return (t0, t1)


def _count(low):
    def parse(text):
        try:
            n = int(text)
        except ValueError:
            n = low - 1
        if n < low:
            raise argparse.ArgumentTypeError(f"must be a whole number >= {low}, got {text!r}")
        return n
    return parse


def build_parser():
    from interception.people import pedestrians
    from interception.simulation import scenarios

    from interception.control.controller import MAX_TURN_FADE
    from interception.simulation.sensing import EstimationConfig

    turn_fade_help = TURN_FADE_HELP.format(high=MAX_TURN_FADE)
    model_help = ("the sensing's model of the person's motion, whose turn rate the goal is predicted with: "
                  f"cv (straight, eq. 7), ct (coordinated turn), imm (both), imm3 (both and a steady turn) "
                  f"(default: {EstimationConfig().model})")
    parser = _Parser(prog="interception", description="Prediction-based interception with a specified approach angle.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    sim = sub.add_parser("simulate", help="simulate one closed-loop episode",
                         description="Simulate one closed-loop episode and report how the interception went.")
    sim.add_argument("--target", default=scenarios.DEFAULT, choices=list(scenarios.SCENARIOS),
                     help="the scenario (default: %(default)s)")
    pos = _number(0.0, low_open=True, what="a finite number")
    sim.add_argument("--beta", type=_number(-math.pi, high=math.pi),
                     help="approach angle in rad, in [-pi, pi]: 0 in front of the person facing them (default), "
                          "pi behind them facing their back; a robot on the far side goes round them at "
                          "2 (d_stop + stop_margin). Held within 15 deg for people walking at 0.4-0.6 m/s (perfect "
                          "sensing; 86 %% with the camera); "
                          "from behind a person walking away at about v_plan (0.8 m/s) it arrives about "
                          "20 deg off, and below 0.4 m/s the walking direction counts only in part")
    sim.add_argument("--horizon", type=_horizon,
                     help="prediction horizon: 'continuous' (default: the time to go, continued continuously "
                          "where the goal cannot be met), 'time-to-go' (tau_max there: the goal leaps) or n samples "
                          "(the paper's fixed n T)")
    sim.add_argument("--no-prediction", action="store_true", help="aim at where the person is now")
    sim.add_argument("--goal", choices=("stand-off", "person"),
                     help="aim at the stand-off point in front of the person (default) or at the person")
    sim.add_argument("--labels", choices=("consistent", "paper"),
                     help="error-coordinate labels: the consistent ones (default) or the paper's eqs. (11)-(12)")
    sim.add_argument("--k1", type=pos, help="gain k1 of eq. (14), 1/s, > 0")
    sim.add_argument("--k2", type=pos, help="gain k2 of eq. (14), 1/s, > 0")
    sim.add_argument("--v-max", type=pos, help="linear speed limit, m/s, > 0")
    sim.add_argument("--omega-max", type=pos, help="angular speed limit, rad/s, > 0")
    sim.add_argument("--d-stop", type=pos, help="stand-off distance, m, > 0")
    sim.add_argument("--duration", type=pos, help="time limit, s, > 0")
    sim.add_argument("--speed", type=_number(0.0, low_open=True, high=3.0),
                     help="the person's walking speed, m/s, in (0, 3] (not for a standing person)")
    sim.add_argument("--seed", type=_seed, help="random seed (sensing noise)")
    sim.add_argument("--perfect-sensing", action="store_true",
                     help="give the controller the true relative state instead of the camera + EKF estimate")
    recordings = ", ".join(pedestrians.RECORDINGS)
    sim.add_argument("--track", metavar="FILE", help="a recorded person instead of --target: an ETH/UCY obsmat file "
                                                     f"or a shipped recording ({recordings})")
    sim.add_argument("--person", type=_seed, metavar="ID", help="the person id in --track")
    sim.add_argument("--robot-start", type=_pose, metavar="X,Y,THETA",
                     help="the robot's start pose, m, m, rad (default: the scenario's; for --track, "
                          "9 m ahead of the person and 3 m to their left, facing across their path)")
    sim.add_argument("--frame-period", type=pos, metavar="S",
                     help="seconds per frame of --track, > 0 (default: inferred from the file)")
    sim.add_argument("--occlude", type=_window, action="append", default=[], metavar="T0,T1",
                     help="the camera sees nothing from T0 to T1 s (repeatable)")
    sim.add_argument("--a-max", type=pos, metavar="A",
                     help="the base's linear acceleration limit, m/s^2, > 0 (default: none; "
                          "a TurtleBot 2 base: 1.0)")
    sim.add_argument("--alpha-max", type=pos, metavar="A",
                     help="the base's angular acceleration limit, rad/s^2, > 0 (default: none; "
                          "a TurtleBot 2 base: 2.0)")
    sim.add_argument("--allow-reverse", action=argparse.BooleanOptionalAction, default=None,
                     help="whether the robot may drive backwards (default: it may)")
    sim.add_argument("--prediction-model", choices=PREDICTION_MODELS, help=model_help)
    sim.add_argument("--turn-fade", type=_turn_fade, metavar="RATE", help=turn_fade_help)
    sim.add_argument("--json", action="store_true", help="print one JSON object")
    sim.add_argument("--plot", metavar="FILE.png", help="draw the paths, distances and angles")
    sim.add_argument("--bag", metavar="OUT", help="also write the episode as a ROS 2 bag (a new folder, MCAP): "
                                                  "/cmd_vel, /odom, /tf, /person/detection, /person/estimate, "
                                                  "/interception/goal")

    tab = sub.add_parser("table", help="the paper's Table I, measured",
                         description="Table I: approach-angle error and arrival time with and without prediction "
                                     "for the straight, sine and circle walkers, over seeded runs with camera "
                                     "noise and the EKF; the paper's numbers beside them.")
    tab.add_argument("--seeds", type=_count(2), default=20, help="seeded runs per row, >= 2 (default: %(default)s)")
    tab.add_argument("--design", choices=("ours", "paper", "both"), default="both",
                     help="the default controller, the paper's (aimed at the person, n = 50), or both (default)")
    tab.add_argument("--perfect-sensing", action="store_true", help="the true state instead of the camera + EKF")
    tab.add_argument("--processes", type=_count(1), default=2, help="worker processes (default: %(default)s)")
    out = tab.add_mutually_exclusive_group()
    tab.add_argument("--prediction-model", choices=PREDICTION_MODELS, help=model_help)
    tab.add_argument("--turn-fade", type=_turn_fade, metavar="RATE", help=turn_fade_help)
    out.add_argument("--json", action="store_true", help="print a JSON list, one object per row")
    out.add_argument("--markdown", action="store_true", help="print a Markdown table")
    tab.add_argument("--quiet", action="store_true", help="no progress bar (shown only on a terminal anyway)")

    fig = sub.add_parser("figures", help="write Fig. 4 and Figs. 6-8 equivalents",
                         description="Write the equivalents of the paper's Fig. 4 (angle errors with and without "
                                     "prediction) and Figs. 6-8 (v and omega, e(t), alpha(t)) as PNG and SVG.")
    fig.add_argument("directory", metavar="DIR", help="where to write the figures (created if missing)")
    fig.add_argument("--seed", type=_seed, default=0, help="random seed of the camera (default: %(default)s)")

    ped = sub.add_parser("pedestrians", help="intercept every recorded person of an obsmat file",
                         description="Run every person of an ETH/UCY obsmat file whose track is long enough and "
                                     "report the success rate, the arrival-time and approach-angle-error "
                                     "distributions, the closest approach and the failures with their reason.")
    ped.add_argument("file", metavar="FILE", help=f"an ETH/UCY obsmat file, or a shipped recording: {recordings}")
    ped.add_argument("--min-duration", type=_number(8.0, what="a number of seconds"), default=12.0,
                     help="only people whose track lasts at least this long, s, >= 8 (default: %(default)s)")
    ped.add_argument("--perfect-sensing", action="store_true", help="the true state instead of the camera + EKF")
    ped.add_argument("--frame-period", type=pos, metavar="S",
                     help="seconds per frame, > 0 (default: inferred from the file)")
    ped.add_argument("--processes", type=_count(1), default=2, help="worker processes (default: %(default)s)")
    ped.add_argument("--prediction-model", choices=PREDICTION_MODELS, help=model_help)
    ped.add_argument("--turn-fade", type=_turn_fade, metavar="RATE", help=turn_fade_help)
    ped.add_argument("--json", action="store_true", help="print one JSON object")
    ped.add_argument("--quiet", action="store_true", help="no progress bar (shown only on a terminal anyway)")

    swp = sub.add_parser("sweep", help="many episodes over a grid or a random sample of parameters",
                         description="Run every combination of the given parameter values (or a random "
                                     "sample of them) with seeds 0..N-1 through the batch engine, write one row "
                                     "per episode to a CSV file and print a summary. Parameters: "
                                     "k1, k2, beta, horizon, v_plan, tau_max, v_max, omega_max, d_stop, predict, "
                                     "speed, rate, sigma_bearing, sigma_depth0, depth_fraction, p_miss, "
                                     "p_outlier, q.")
    swp.add_argument("--target", action="append", choices=list(scenarios.SCENARIOS),
                     help="a scenario (repeat for several; default: %s)" % scenarios.DEFAULT)
    swp.add_argument("--param", action="append", default=[], metavar="NAME=VALUES",
                     help="values of a parameter: a list (k1=1,1.5,2), a grid LOW:HIGH:COUNT (k1=0.5:3:6), "
                          "or for --random an interval LOW:HIGH (repeat for several)")
    swp.add_argument("--random", type=_count(1), metavar="N", help="N random combinations instead of the full grid")
    swp.add_argument("--sample-seed", type=_seed, default=0, help="seed of the random combinations (default: 0)")
    swp.add_argument("--seeds", type=_count(1), default=10, help="seeded runs per combination, >= 1 "
                                                                 "(default: %(default)s)")
    swp.add_argument("--output", metavar="FILE", default="sweep.csv",
                     help="the rows: CSV, or Parquet for a .parquet name (needs pyarrow) (default: %(default)s)")
    swp.add_argument("--processes", type=_count(1), default=os.cpu_count() or 1,
                     help="local worker processes (default: the cores, %(default)s)")
    swp.add_argument("--scheduler", metavar="ADDRESS",
                     help="send the batches to this Dask scheduler (e.g. tcp://host:8786) instead of local cores")
    swp.add_argument("--engine", choices=("auto", "compiled", "vm"), default="auto",
                     help="compiled C (auto: when a compiler works) or casadi's virtual machine")
    swp.add_argument("--perfect-sensing", action="store_true", help="the true state instead of the camera + EKF")
    swp.add_argument("--prediction-model", choices=PREDICTION_MODELS, help=model_help)
    swp.add_argument("--turn-fade", type=_turn_fade, metavar="RATE", help=turn_fade_help)
    swp.add_argument("--json", action="store_true", help="print one JSON object (the summary) instead of text")
    swp.add_argument("--quiet", action="store_true", help="no progress bar (shown only on a terminal anyway)")

    from interception.comparison import compare
    from interception import interceptors

    cmp_ = sub.add_parser("compare", help="interceptors against each other and the minimum-time oracle",
                          description="Rows are interceptors, one table per scenario: success rate, arrival time "
                                      "and its ratio to the oracle's minimum, approach-angle error, closest "
                                      "distance, control effort; for a recorded file the oracle's rate beside it. "
                                      "Default: the Table I walkers and the recordings in the package's data "
                                      "folder.")
    cmp_.add_argument("--scenarios", type=_names(list(scenarios.SCENARIOS), "scenarios"), metavar="NAMES",
                      help="comma-separated synthetic scenarios (default: %s)" % ",".join(scenarios.TABLE_I))
    cmp_.add_argument("--track", action="append", metavar="FILE",
                      help="a recorded ETH/UCY obsmat file (repeat for several)")
    cmp_.add_argument("--interceptors", type=_names(list(interceptors.NAMES), "interceptors"), metavar="NAMES",
                      help="comma-separated, of %s (default: all)" % ",".join(interceptors.NAMES))
    cmp_.add_argument("--seeds", type=_count(1), default=20, help="seeded runs per synthetic scenario, >= 1 "
                                                                  "(default: %(default)s)")
    cmp_.add_argument("--min-duration", type=_number(8.0, what="a number of seconds"), default=compare.MIN_DURATION,
                      help="only people whose track lasts at least this long, s, >= 8 (default: %(default)s)")
    cmp_.add_argument("--perfect-sensing", action="store_true", help="the true state instead of the camera + EKF")
    cmp_.add_argument("--processes", type=_count(1), default=2, help="worker processes (default: %(default)s)")
    cmp_.add_argument("--plots", metavar="DIR", help="write the paths of every scenario here (PNG)")
    cmp_.add_argument("--prediction-model", choices=PREDICTION_MODELS, help=model_help)
    cmp_.add_argument("--recompute", action="store_true",
                      help="solve the shipped recordings' oracles anew and rewrite their record "
                           "(interception/data/oracles.json) before comparing")
    out_ = cmp_.add_mutually_exclusive_group()
    out_.add_argument("--json", action="store_true", help="print a JSON list, one object per (interceptor, scenario)")
    out_.add_argument("--markdown", action="store_true", help="print Markdown tables")

    reg = sub.add_parser("regenerate", help="rewrite the generated casadi functions from derivations/",
                         description="Rewrite interception/generated/ from the sympy derivations.")
    reg.add_argument("--check", action="store_true", help="exit 1 and name what is stale instead of writing")

    exp = sub.add_parser("export", help="the controller and its filter as a C99 library",
                         description="Write the controller and the EKF as a C99 library: the casadi Functions the "
                                     "package runs, generated to C, with interception.h (the API), a Makefile "
                                     "building libinterception.a and an example that replays one default episode "
                                     "(episode.csv) and compares its commands with the Python path's.")
    exp.add_argument("language", choices=("c",), help="the language (c)")
    exp.add_argument("directory", metavar="DIR", help="where to write the library (created if missing)")
    exp.add_argument("--build", action="store_true", help="also run make there and the example")
    exp.add_argument("--prediction-model", choices=PREDICTION_MODELS,
                     help="the filter of the person's motion the library runs: cv (straight, eq. 7), ct "
                          "(coordinated turn), imm (both; the goal is predicted with its turn rate), imm3 "
                          "(both and a steady turn) "
                          f"(default: {EstimationConfig().model})")
    exp.add_argument("--turn-fade", type=_turn_fade, metavar="RATE",
                     help=turn_fade_help)

    rep = sub.add_parser("replay", help="the filter and the controller on a ROS 2 bag's detections and odometry",
                         description="Read the person's detections (geometry_msgs/msg/PointStamped in base_link) "
                                     "and the robot's odometry (nav_msgs/msg/Odometry) from a ROS 2 bag, run the "
                                     "EKF and the controller offline with the default scenario's settings, one "
                                     "step per odometry message, and report the commands they would have sent, "
                                     "beside the bag's /cmd_vel when it has one.")
    rep.add_argument("bag", metavar="BAG", help="a rosbag2 folder (MCAP or SQLite storage)")
    rep.add_argument("--out", metavar="FILE.csv", help="write the commands: t, v, omega, mode (and the bag's)")
    rep.add_argument("--plot", metavar="FILE.png", help="plot the replayed commands beside the bag's /cmd_vel")
    rep.add_argument("--odom-topic", default="/odom", help="odometry topic (default: %(default)s)")
    rep.add_argument("--detection-topic", default="/person/detection", help="detection topic (default: %(default)s)")
    rep.add_argument("--cmd-topic", default="/cmd_vel", help="command topic to compare with (default: %(default)s)")
    rep.add_argument("--json", action="store_true", help="print one JSON object")
    ver = sub.add_parser("verify", help="the claims about the loop that runs: proofs, certificates, tests",
                         description="Run the symbolic proofs, the interval-arithmetic certificates and a "
                                     "falsification pass; report each claim with its method, status and figures. "
                                     "Exit 1 if a claim proven or certified in the committed record is not now.")
    ver.add_argument("--json", action="store_true", help="print one JSON object {\"claims\": [...]}")
    ver.add_argument("--thorough", action="store_true",
                     help="longer periods, more goal speeds, distances and gain pairs, a deeper depth limit "
                          "(half an hour)")
    ver.add_argument("--write-record", action="store_true", help="store the statuses as the new record")
    ver.add_argument("--save", metavar="FILE.json",
                     help="also write the JSON report, keyed by the hash of its inputs, to FILE.json "
                          "(the book reads it while the key matches)")
    return parser


def _plot_file(path):
    """A ValueError unless a plot can be written to ``path`` (checked before the episode runs)."""
    path = pathlib.Path(path)
    if path.is_dir():
        raise ValueError(f"--plot must name a file, got the folder {str(path)!r}")
    folder = path.parent
    if not folder.is_dir():
        what = "is a file, not a folder" if folder.exists() else "does not exist"
        raise ValueError(f"--plot {str(path)!r}: the folder {str(folder)!r} {what}")


def _figures_folder(path):
    """``path`` as a folder that exists (created if missing), or a ValueError saying why it cannot be."""
    path = pathlib.Path(path)
    if path.exists() and not path.is_dir():
        raise ValueError(f"DIR must be a folder, got the file {str(path)!r}")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"DIR {str(path)!r} cannot be created: {exc.strerror or exc}") from None
    return path


def _names(allowed, what):
    def parse(text):
        names = [n.strip() for n in text.split(",") if n.strip()]
        bad = [n for n in names if n not in allowed]
        if bad or not names:
            raise argparse.ArgumentTypeError(f"{what} must be a comma-separated list of {', '.join(allowed)}, "
                                             f"got {text!r}")
        return names
    return parse


def _compare(args):
    from interception.simulation import scenarios
    from interception.comparison import compare

    given = args.scenarios is not None or args.track is not None
    names = args.scenarios or ([] if given else list(scenarios.TABLE_I))
    tracks = args.track or ([] if given else None)
    kwargs = {} if args.interceptors is None else {"interceptor_names": args.interceptors}
    if args.recompute:
        from interception.comparison import oracle_record

        n = oracle_record.recompute(args.processes, progress=True)
        print(f"{n} oracles recorded in {oracle_record.PATH}", file=sys.stderr)
    rows = compare.compare(names, tracks, seeds=args.seeds, min_duration=args.min_duration,
                           perfect=args.perfect_sensing, processes=args.processes, plots=args.plots,
                           model=_prediction_model(args), **kwargs)
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        print(compare.text(rows, markdown=args.markdown))
    return 0


def _simulate(args):
    from interception.simulation import metrics
    from interception.simulation import simulation
    from interception.simulation import scenarios
    from interception.people.walkers import StandingPerson

    if args.plot:
        _plot_file(args.plot)
    if args.track is not None:
        if args.person is None:
            raise ValueError("--track needs --person ID")
        scenario = scenarios.recorded(args.track, args.person, robot_start=args.robot_start,
                                      frame_period=args.frame_period)
    elif args.person is not None:
        raise ValueError("--person needs --track FILE")
    elif args.frame_period is not None:
        raise ValueError("--frame-period needs --track FILE")
    else:
        scenario = scenarios.get(args.target)
        if args.robot_start is not None:
            scenario = scenario.replace(robot_start=args.robot_start)
    if args.speed is not None:
        if isinstance(scenario.walker, StandingPerson):
            raise ValueError(f"--speed: the person of {scenario.name} stands still; choose a walking --target")
        scenario = scenario.with_speed(args.speed)
    changes = {k: getattr(args, a) for k, a in (
        ("beta", "beta"), ("k1", "k1"), ("k2", "k2"), ("v_max", "v_max"), ("omega_max", "omega_max"),
        ("d_stop", "d_stop"), ("goal", "goal"), ("labels", "labels"), ("a_max", "a_max"),
        ("alpha_max", "alpha_max"), ("allow_reverse", "allow_reverse"), ("turn_fade", "turn_fade"))
        if getattr(args, a) is not None}
    if args.horizon is not None:
        if args.horizon in ("time-to-go", "continuous"):
            changes["horizon_mode"] = args.horizon
        else:
            changes.update(horizon_mode="fixed", horizon=args.horizon)
    if args.no_prediction:
        changes["predict"] = False
    config = scenario.controller.replace(**changes)
    if args.seed is not None:
        scenario = scenario.replace(seed=args.seed)
    if _prediction_model(args) is not None:
        scenario = scenario.replace(estimation=scenario.estimation.replace(model=args.prediction_model))
    if args.occlude:
        if args.perfect_sensing:
            raise ValueError("--occlude needs the camera (not --perfect-sensing)")
        e = scenario.estimation
        scenario = scenario.replace(estimation=e.replace(camera=e.camera.replace(
            occlusions=e.camera.occlusions + tuple(args.occlude))))
    sensing = scenario.sensing(perfect=args.perfect_sensing)
    if args.bag:
        from interception import bags
        from interception.export.record import RecordingCameraEKF

        if args.perfect_sensing:
            raise ValueError("--bag records the camera's detections; it cannot be used with --perfect-sensing")
        bags.check_new(args.bag)
        bags._rosbags()
        sensing = RecordingCameraEKF(scenario.estimation, seed=scenario.seed)
    episode = simulation.simulate(scenario, config, sensing=sensing, duration=args.duration)
    if episode.arrival_index == 0:
        raise ValueError(f"the person starts {episode.distance[0]:.2f} m from the robot, within the stand-off "
                         f"(d_stop {config.d_stop:g} m and its margins): nothing to intercept; "
                         "choose a smaller --d-stop or another --robot-start")
    report = dict(episode.metrics)
    from interception.simulation import metrics
    report["failure_reason"] = metrics.failure(episode)
    report["max_goal_step_m"] = metrics.max_goal_step(episode)
    if args.track is not None:
        from interception.people import pedestrians
        report["frame_period_s"] = pedestrians.clock(args.track, args.frame_period).frame_period_s
    report["controller"] = config.as_dict()
    report["sensing"] = episode.sensing.get("sensing")
    if not args.perfect_sensing:
        report["estimation"] = episode.sensing
    if args.plot:
        from interception import plotting
        plotting.plot_episode(episode, args.plot)
        report["plot"] = args.plot
    if args.bag:
        from interception.export.record import Recording

        bags.write(args.bag, Recording(episode, sensing.detections, sensing.covariances))
        report["bag"] = args.bag
    if args.json:
        print(json.dumps(_finite(report), indent=2))
    else:
        print(_summary(report))
    return 0


def _finite(value):
    """``value`` with every non-finite float replaced by None (JSON has no NaN)."""
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _summary(r):
    lines = [f"scenario {r['scenario']}: " + ("intercepted" if r["intercepted"] else
                                              f"NOT intercepted ({r.get('failure_reason') or 'unknown'})")]
    if r["arrived"]:
        angle = r["approach_angle_error_deg"]
        lines.append(f"  arrived after {r['arrival_time_s']:.2f} s; approach-angle error "
                     + ("n/a (person standing)" if angle is None else f"{angle:+.1f} deg")
                     + f" (tolerance {r['angle_tolerance_deg']:.0f} deg)")
    else:
        lines.append(f"  did not reach the stand-off within {r['duration_s']:.1f} s")
    lines.append(f"  facing error {'after the final turn' if r['arrived'] else 'at the end'} "
                 f"{r['heading_error_deg']:+.2f} deg; "
                 f"closest {r['min_distance_m']:.3f} m (stand-off {r['d_stop_m']:.2f} m); "
                 f"path {r['path_length_m']:.1f} m")
    moving = r["min_distance_robot_moving_m"]
    lines.append("  closest while driving towards the person "
                 + ("-" if moving is None else f"{moving:.3f} m")
                 + f"; blind driving {r['blind_driving_s']:.2f} s, no confirmed track {r['track_lost_s']:.2f} s, "
                 f"phantom {r['phantom_s']:.2f} s")
    if "estimation" in r:
        s = r["estimation"]
        lines.append(f"  camera + EKF: RMS error {_fmt(s['rms_position_error'], '.2f')} m, "
                     f"{_fmt(s['rms_velocity_error'], '.2f')} m/s; "
                     f"mean NEES {_fmt(s['mean_nees'], '.1f')}, NIS {_fmt(s['mean_nis'], '.1f')} "
                     f"({100 * s['nis_outside_gate']:.1f} % outside the gate); "
                     f"{s['rejected']} detections rejected, {s['rejected_outliers']} of {s['outliers']} false ones")
    if "plot" in r:
        lines.append(f"  plot written to {r['plot']}")
    if "bag" in r:
        lines.append(f"  bag written to {r['bag']}")
    return "\n".join(lines)


def _fmt(x, spec):
    """``x`` formatted, or "n/a" where it is undefined (e.g. no detection accepted yet)."""
    return "n/a" if x is None or not math.isfinite(x) else format(x, spec)


def _prediction_model(args):
    """--prediction-model (None: the scenario's), refused with --perfect-sensing (it names the
    camera's estimator)."""
    if args.perfect_sensing and args.prediction_model not in (None, "cv"):
        raise ValueError(f"--prediction-model {args.prediction_model} is the camera's estimator; it cannot be "
                         "used with --perfect-sensing")
    return args.prediction_model


def _table(args):
    from interception.comparison import experiments

    designs = ("ours", "paper") if args.design == "both" else (args.design,)
    rows = experiments.table_i(args.seeds, designs, perfect=args.perfect_sensing, processes=args.processes,
                               progress=not args.quiet, model=_prediction_model(args), turn_fade=args.turn_fade)
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        print(experiments.table_text(rows, markdown=args.markdown))
    return 0


def _figures(args):
    from interception.comparison import experiments

    for path in experiments.write_figures(_figures_folder(args.directory), seed=args.seed):
        print(path)
    return 0


def _pedestrians(args):
    from interception.people import pedestrians
    from interception.comparison import experiments

    pedestrians.load(args.file, args.frame_period)  # a bad file fails here, before any worker starts
    report = experiments.pedestrian_sweep(args.file, args.min_duration, perfect=args.perfect_sensing,
                                          processes=args.processes, frame_period=args.frame_period,
                                          progress=not args.quiet, model=_prediction_model(args),
                                          turn_fade=args.turn_fade)
    if args.json:
        print(json.dumps(_finite(report), indent=2))
    else:
        print(experiments.pedestrian_text(report))
    return 0


def _regenerate(args):
    try:
        from derivations.__main__ import main as derive
    except ImportError as exc:
        print(f"interception regenerate: error: needs the derivations and sympy ({exc}); "
              "install with: pip install 'interception[derive]'", file=sys.stderr)
        return 2
    return derive(["--check"] if args.check else [])


def _export(args):
    from interception.export import c

    scenario = c.with_model(model=args.prediction_model, turn_fade=args.turn_fade)
    names = c.export(args.directory, scenario, build=args.build)
    print(f"wrote {len(names)} files to {args.directory}: {', '.join(names)}")
    if args.build:
        import subprocess

        run = subprocess.run(["./example", "episode.csv"], cwd=args.directory, capture_output=True, text=True)
        print(f"built libinterception.a and example; ./example episode.csv: {run.stderr.strip()}")
        return 0 if run.returncode == 0 else 1
    print(f"build with: make -C {args.directory}; run the example with: make -C {args.directory} run")
    return 0


def _replay(args):
    from interception import bags

    topics = {"odom": args.odom_topic, "detection": args.detection_topic, "cmd_vel": args.cmd_topic}
    result = bags.replay(args.bag, topics=topics)
    report = {"bag": args.bag, **result.summary()}
    if args.out:
        bags.write_commands(result, args.out)
        report["out"] = args.out
    if args.plot:
        bags.plot(result, args.plot)
        report["plot"] = args.plot
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    line = (f"replayed {report['steps']} steps ({report['duration_s']:.2f} s) of {args.bag}: "
            f"{report['detections_used']} detections used, {report['detections_skipped']} skipped; "
            + ("reached the stop" if report["stopped"] else "did not reach the stop"))
    if "max_difference_from_recorded" in report:
        line += f"; largest difference from {args.cmd_topic}: {report['max_difference_from_recorded']:.3g}"
    print(line)
    for key in ("out", "plot"):
        if key in report:
            print(f"  {key} written to {report[key]}")
    return 0


def _sweep(args):
    from interception.simulation import scenarios
    from interception.comparison import sweep

    specs = sweep.parse(args.param)
    sweep.check_output(args.output)
    rows, info = sweep.run(args.target or [scenarios.DEFAULT], specs, args.seeds, args.random, args.sample_seed,
                           args.perfect_sensing, args.engine, args.processes, args.scheduler,
                           progress=not args.quiet, model=_prediction_model(args), turn_fade=args.turn_fade)
    sweep.write(rows, args.output)
    report = sweep.summary(rows, list(specs))
    if args.json:
        print(json.dumps({**info, "output": args.output, **report}, indent=2))
    else:
        print(sweep.text(info, report, args.output))
    return 0


def _verify(args):
    # the claims are checked on the derivations: they need sympy and python-flint
    missing = [m for m in ("sympy", "flint") if importlib.util.find_spec(m) is None]
    if missing:
        print(f"interception verify: error: needs sympy and python-flint (missing: {', '.join(missing)}); "
              "install with: pip install 'interception[verify]'", file=sys.stderr)
        return 2
    from derivations.certify import report

    return report.main(as_json=args.json, thorough=args.thorough, write_record=args.write_record,
                       save=args.save)


def main(argv=None):
    args = build_parser().parse_args(argv)
    try:
        if args.command == "simulate":
            return _simulate(args)
        if args.command == "table":
            return _table(args)
        if args.command == "figures":
            return _figures(args)
        if args.command == "pedestrians":
            return _pedestrians(args)
        if args.command == "sweep":
            return _sweep(args)
        if args.command == "export":
            return _export(args)
        if args.command == "replay":
            return _replay(args)
        if args.command == "compare":
            return _compare(args)
        if args.command == "verify":
            return _verify(args)
        return _regenerate(args)
    except ValueError as exc:  # a parameter out of range that only the model can tell
        print(f"interception {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # the reader closed the pipe (e.g. `| head`): not an error
        sys.stdout = open(os.devnull, "w")
        return 0
    except OSError as exc:  # a file that cannot be written after all (e.g. under /proc)
        where = f": {exc.filename}" if exc.filename else ""
        print(f"interception {args.command}: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
