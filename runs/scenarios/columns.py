"""What the result columns several scenarios share mean, said once; a scenario picks the ones it writes
(``pick``) and adds its own. ``runs.data_dictionary`` turns these into the pages in ``docs/results/``."""

from __future__ import annotations

RUN = {
    "run_id": "The run's number in the experiment, four digits (`0000`); per-run files are named by it. "
              "`runs.results.read_results` reads it as a string",
    "scenario": "The scenario that ran",
    "replicate": "Which replicate of its grid point (0, 1, ...); runs of one replicate share a seed",
    "seed": "The run's seed, from the experiment's root seed and the replicate",
    "status": "`ok`; `timeout` (the scenario's own limit was reached first); `error` (an exception: "
              "logs/RUN.log holds it); `agent_lost` (live mode: an agent went silent)",
}

METRIC = {
    "sim_time_s": "Simulated time when the run ended",
    "mean_distance_m": "Mean over robots of the distance each drove (its body's path on the floor)",
    "robot_collisions": "Contacts between two robots, each counted once",
    "wall_collisions": "Contacts of a robot with a wall, summed over robots",
    "frames_sent": "Radio frames the robots handed to their radios, summed over robots",
    "frames_received": "Frames the robots' radios received and passed up, summed over robots "
                       "(a broadcast counts once per receiver)",
}

ROBOT = {
    "robot": "The robot's id (0, 1, ...: its place in the run's list of robots)",
    "platform": "The robot model (`testbed.platforms`)",
    "distance_m": "Distance the robot drove (its body's path on the floor)",
    "robot_collisions": "Contacts this robot had with other robots (a contact counts for both robots)",
    "wall_collisions": "Contacts of this robot with a wall",
    "final_x_m": "Where the robot ended, x (arena frame: origin at the marked area's corner)",
    "final_y_m": "Where the robot ended, y",
    "final_heading_rad": "The robot's heading at the end, counter-clockwise from +x",
    "frames_sent": "Radio frames this robot handed to its radio",
    "frames_received": "Frames this robot's radio received and passed up",
    "alive": "false if the robot died during the run (a fault the experiment set)",
}

TRAJECTORY = {
    "t_s": "Simulated time of the sample",
    "robot": "Robot id (-1 for a movable object such as seed 003's box)",
    "x_m": "Position, x (arena frame)",
    "y_m": "Position, y",
    "heading_rad": "Heading, counter-clockwise from +x",
}

MESSAGE = {
    "t_s": "When the frame's reception ended (or the attempt was given up)",
    "frame": "The frame's number in the run, one per frame handed to a radio",
    "attempt": "Transmission attempt (0; retries of a unicast count up)",
    "kind": "`data` or `ack`",
    "source": "Sending node",
    "destination": "Addressed node (65535: broadcast)",
    "receiver": "The node this row is about (empty for a fate at the sender)",
    "payload_bytes": "MAC payload length",
    "fate": "`received`, or why not: at the receiver `noise` (too weak, or bit errors, with interference "
            "below the noise floor), `collision` (lost with interference above it), `busy` (the receiver "
            "was sending or locked onto another frame), `host_drop` (dropped between radio and host, or the "
            "node was off), `duplicate` (a retried unicast seen before); at the sender (no receiver) "
            "`host_drop` (queue full, or lost before the radio), `channel_access_failure` (CSMA gave up), "
            "`no_ack` (a unicast's retries ran out)",
    "rssi_dbm": "Received signal strength of the frame at the receiver",
    "sinr_db": "Its signal to interference and noise ratio over the frame (the lowest segment)",
}


def pick(table: dict[str, str], *names: str) -> dict[str, str]:
    """The named entries of a shared table, in the order given (a KeyError names a column not shared)."""
    return {name: table[name] for name in names}
