"""The settings of SAC and of training, as typed data without torch, so the CLI can offer
their flags without importing the learning code."""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

from harl_aim.config import FieldError, check_fields, param
from harl_aim.reservation.table import ARRIVALS, CLAIMS, ORDER_BY, ORDERS
from harl_aim.rl.hierarchy import LOWER_DT
from harl_aim.rl.observations import EGO_CONFLICTS, LAYOUTS
from harl_aim.rl.process import TABLE_RULES, learned_method, reward_scheme
from harl_aim.scenario.config import CONTROL_ZONE_M, ScenarioConfig

START_ACTIONS = ("uniform", "table-rule")
RULE_NOISE = 0.25
"""The table rule's start actions: Gaussian noise of this share of the action range."""

PRECISIONS = ("auto", "float32", "bfloat16")


@dataclass(frozen=True)
class SACConfig:
    gamma: float = param(0.99, "discount factor (Table 3)", "", gt=0, le=1)
    lr: float = param(3e-4, "learning rate of every network (Table 3)", "", gt=0)
    batch_size: int = param(256, "batch size (Table 3)", "", ge=1)
    buffer_size: int = param(500_000, "replay memory per agent (Table 3)", "transitions", ge=1)
    tau: float = param(0.005, "rate of the exponential average of V_bar (Haarnoja 2018)", "",
                       gt=0, le=1)
    alpha: float = param(0.2, "initial temperature (Table 3)", "", gt=0)
    autotune: int = param(1, "tune alpha automatically (1) or keep it (0)", "", ge=0, le=1)
    twin_q: int = param(1, "two Q networks and their minimum (1) or one (0)", "", ge=0, le=1)
    hidden: int = param(128, "units of each of the two hidden layers (the paper gives none; "
                        "chosen by measurement, docs/design.md)", "", ge=1)
    precision: str = param("auto", "the updates' products over the observations (the first "
                           "layers): float32, bfloat16 (weights, other layers and optimizer "
                           "stay float32), or auto (bfloat16 where the CPU has bfloat16 units: "
                           "AMX or AVX-512 BF16)",
                           choices=PRECISIONS)
    imitate: float = param(0.0, "weight of a behaviour-cloning term in the actors' loss that "
                           "pulls each agent's mean action towards the table's rule, relative "
                           "to the critics' mean |Q| (as TD3+BC, Fujimoto and Gu 2021); 0: "
                           "SAC's loss alone, the paper (docs/design.md, 'Teaching the "
                           "table's rule')", "", ge=0, le=100)
    imitate_brake: float = param(0.0, "extra weight of the behaviour-cloning term on the "
                                 "decisions where the rule holds a CAV below the highest "
                                 "action (each such row counts 1 + this); they are rare, and "
                                 "a CAV that brakes too little there collides (docs/design.md, "
                                 "'Weighting the rule's braking')", "", ge=0, le=1000)

    def __post_init__(self) -> None:
        check_fields(self)


@dataclass(frozen=True)
class TrainConfig:
    """How a learned method is trained (the SAC settings are in SACConfig)."""

    method: str = param("harl", "harl (four agents) or sac (the single-level baseline)",
                        allowed="harl, sac")
    epochs: int = param(10, "epochs to train in all (the paper's N_epoch is 100)", "", ge=1,
                        le=100_000)
    episode_length: float = param(600.0, "controlled simulated time of one epoch", "s", gt=0,
                                  le=86_400)
    warmup: float = param(60.0, "simulated time without control before each episode", "s",
                          ge=0, le=3600)
    learning_starts: float = param(300.0, "simulated training time with random actions before "
                                   "the policies act and learn (the paper's start time)", "s",
                                   ge=0)
    start_actions: str = param("uniform", "the actions before learning starts: uniform random "
                               "(uniform, SAC's), or the table's own rule with Gaussian noise of "
                               "a quarter of the action range (table-rule: brake as hard as the "
                               "agents may when the table says clash, else speed up; "
                               "docs/design.md, 'Starting from the table's rule')",
                               choices=START_ACTIONS)
    rule: str = param("stop", "the table's rule that --start-actions table-rule and --imitate "
                      "follow: brake as hard as the agents may while the table says clash "
                      "(stop), or keep rolling at the highest speed from which the CAV can "
                      "still stop before its line (roll; docs/design.md, 'Rolling to the line')",
                      choices=TABLE_RULES)
    updates_per_step: int = param(1, "gradient updates of each agent per lower decision",
                                  "", ge=0, le=64)
    seed: int = param(1, "seed of the networks, the demand and the random actions", "", ge=0,
                      lt=2**31)
    control_zone: float = param(CONTROL_ZONE_M, "length of the optimization area before the "
                                "stop line", "m", gt=0)
    mix_flows: str = param("", "comma-separated flows to train over, one per episode in turn; "
                           "none: --flow alone", "veh/lane/h", allowed="each in (0, 3600]")
    mix_hv_shares: str = param("", "comma-separated HV shares to train over, each with every "
                               "flow in turn; none: --hv-share alone", allowed="each in [0, 1]")
    rewards: str = param("paper", "reward scheme: paper (the paper's table-based rewards "
                         "alone), safety (they, plus a cost of collisions and of waiting "
                         "that grows), slots (safety's, plus a collision's cost to the area "
                         "agents for a CAV that crosses the stop line without a clear slot) "
                         "or time (safety's without the table's clash terms, for --shield 1; "
                         "rl/rewards.py)", allowed="paper, safety, slots, time")
    hold_rule: int = param(1, "the paper's HOLD rule: a CAV that clashes but was assigned at "
                           "the previous decision keeps its speed (1, the paper), or takes its "
                           "agents' action (0; docs/design.md, 'Reward schemes')", "", ge=0,
                           le=1)
    arrival: str = param("speed", "where the expected reservation table puts a vehicle on a "
                         "conflict point: from d/v on (speed, the paper), from the earliest "
                         "time it can get there (window; docs/design.md, 'Arrival windows'), "
                         "or so, but an HV standing still at d/v, as it is yielding "
                         "(window-yielding-hvs; docs/design.md, 'Standing HVs yield')",
                         choices=ARRIVALS)
    clearance: float = param(0.0, "the expected reservation table's conflict points widened "
                             "along both paths to where their centre lines come closer than "
                             "this (a vehicle's width plus a gap; docs/design.md, 'Conflict "
                             "points with a width'); 0: the paper's points", "m", ge=0, le=10)
    order: str = param("last-point", "the expected reservation table's assignment order: "
                       "closest to the last conflict point first (last-point, the paper), the "
                       "vehicles inside the junction first (entered; docs/design.md, 'Who is "
                       "assigned first'), or those that can no longer stop first, none before "
                       "the one ahead on its lane (committed; 'Claims for going now')",
                       choices=ORDERS)
    claim: str = param("speed", "how long a CAV holds a point in the expected reservation "
                       "table: until (d + l)/v (speed, the paper), or, while it can still stop, "
                       "as long as going now would take (go-now; docs/design.md, 'Claims for "
                       "going now')", choices=CLAIMS)
    hv_right_of_way: int = param(0, "in the expected reservation table, a CAV that can still "
                                 "stop clashes with every HV that has the right of way over "
                                 "it and asks for one of its slots (with a gap of 1 s), "
                                 "whatever the order (1; docs/design.md, 'HVs keep their right "
                                 "of way'), or only with vehicles assigned before it (0, the "
                                 "paper)", "", ge=0, le=1)
    turn_speeds: int = param(0, "in the expected reservation table, a vehicle faster than its "
                             "turn's speed limit leaves each point at that limit (1), or at its "
                             "speed (0, the paper)", "", ge=0, le=1)
    order_by: str = param("distance", "in the expected reservation table, what the order "
                          "ranks by: the distance to the last conflict point (distance, the "
                          "paper) or the earliest time the vehicle can get there (time; "
                          "docs/design.md, 'Who is first by time')", choices=ORDER_BY)
    queues: int = param(0, "in the expected reservation table, a vehicle reaches each conflict "
                        "point no earlier than the vehicle ahead of it on its movement (1; "
                        "docs/design.md, 'Queues keep their order'), or as early as its own "
                        "speed allows (0, the paper)", "", ge=0, le=1)
    standing_hvs: int = param(0, "in the expected reservation table, an HV standing with its "
                              "body on a conflict point holds it before every other vehicle, "
                              "whatever the order (1; docs/design.md, 'A standing HV is in the "
                              "way'), or by its place in the order alone (0, the paper)", "",
                              ge=0, le=1)
    hvs_give_way: int = param(0, "in the expected reservation table, an HV more than a length "
                              "before its line holds none of its slots on a point it can still "
                              "stop before against a vehicle "
                              "whose movement has the right of way over its own, as SUMO holds "
                              "it for that vehicle (1; docs/design.md, 'HVs give way, and get "
                              "their turn'), or by its place in the order (0, the paper)", "",
                              ge=0, le=1)
    hvs_wait_inside: int = param(0, "in the expected reservation table, with --hvs-give-way 1: "
                                 "an HV of a movement SUMO holds inside the junction (a left "
                                 "turn's internal junction) that can still stop there gives "
                                 "way there too, within a length of its line and past it (1; "
                                 "docs/design.md, 'HVs wait inside the junction too'), or "
                                 "counts as it ranks there (0)", "", ge=0, le=1)
    front_hvs: int = param(0, "in the expected reservation table, with --hv-right-of-way 1: a "
                           "CAV that can still stop gives way to an HV of another movement "
                           "standing at the front of its lane, whichever movement has the "
                           "right of way (1; "
                           "docs/design.md, 'HVs give way, and get their turn'), or only to "
                           "the HVs with it (0)", "", ge=0, le=1)
    follow_own: int = param(0, "in the expected reservation table, a vehicle does not clash "
                            "with an earlier-assigned vehicle of its own movement, behind which "
                            "SUMO's car following keeps it (1; docs/design.md, 'A queue follows "
                            "its leader'), or does (0, the paper)", "", ge=0, le=1)
    waiting_credit: float = param(0.0, "in the expected reservation table, with --order-by "
                                  "time: each second a vehicle has stood before its line ranks "
                                  "it as if it could get to its last conflict point this many "
                                  "seconds sooner (docs/design.md, 'Waiting earns its turn'); "
                                  "0: by that time alone", "", ge=0, le=10)
    lane_queues: int = param(0, "in the expected reservation table, a vehicle reaches its "
                             "conflict points no earlier than every vehicle ahead of it on its "
                             "entrance lane reaches its first, whatever their movements (1; "
                             "docs/design.md, 'A lane's queue'), or by --queues alone (0)", "",
                             ge=0, le=1)
    wait_inside: int = param(0, "in the expected reservation table, a CAV that gives way "
                             "waits past its line where SUMO's drivers of its movement wait "
                             "inside the junction (a left turn's internal junction), short of "
                             "the movements that do not yield to it (1; docs/design.md, "
                             "'Waiting inside the junction'), or at its stop line (0, the "
                             "paper)", "", ge=0, le=1)
    follow_lanes: int = param(0, "a CAV's speed is capped so that it can still stop behind a "
                              "vehicle of another movement from its entrance lane while their "
                              "paths have not parted (1; docs/design.md, 'Following into the "
                              "junction'), or left to SUMO's car following (0, the paper)", "",
                              ge=0, le=1)
    line_guard: int = param(0, "a CAV that the table says clashes is held, before its line, to "
                            "the highest speed from which it can still stop there (1; "
                            "docs/design.md, 'A guard at the line'), or takes its agents' "
                            "action (0, the paper)", "", ge=0, le=1)
    observation: str = param("flat", "the agents' view: flat (the paper's, per connection of "
                             "the junction it was trained on) or local (the ego and its nearest "
                             "vehicles: one policy for any junction; docs/design.md, "
                             "'Observations')", choices=LAYOUTS)
    ego_conflict: str = param("either", "the ego's own in-conflict input: in the set Lc, "
                              "clashing or clashed (either, the paper), or clashing alone, the "
                              "table asking it to give way (clash; docs/design.md, 'Teaching "
                              "the table's rule')", choices=EGO_CONFLICTS)
    stopping_inputs: int = param(0, "with --observation local, the ego's distance to where it "
                                 "must be able to stop and its speed margin there as two more "
                                 "inputs (1; docs/design.md, 'Stopping inputs'), or not (0)",
                                 "", ge=0, le=1)
    mix_nets: str = param("", "comma-separated nets to train over, one per episode in turn "
                          "(default: the generated junction; needs --observation local); none: "
                          "--net alone", allowed="paths of .net.xml files, or default")
    checkpoint_every: int = param(1, "epochs between two saves of checkpoints/last.pt, the "
                                  "state --resume needs (it holds the replay memories, GBs); "
                                  "the last epoch is always saved", "epochs", ge=1, le=100_000)
    shield: int = param(0, "train behind harl-shield's safety layer (1: the reservation "
                        "core drives every CAV at the policy's speed wherever that is safe, "
                        "and the HVs wait at its virtual light; a policy for harl-shield) or "
                        "without (0, the paper)", "", ge=0, le=1)
    reward_scale: float = param(1.0, "the agents learn from the rewards times this (the log "
                                "shows them unscaled; the paper's -300 against SAC's target "
                                "entropy: docs/design.md, 'Reward scale')", "", gt=0, le=1000)
    eval_every: int = param(0, "epochs between two evaluation episodes (each scenario of the "
                            "mix once, the mean actions, as `evaluate` acts, on demands no "
                            "training episode draws), which then choose best.pt; 0: none, "
                            "best.pt by the training episodes (docs/design.md, 'The best "
                            "checkpoint')", "epochs", ge=0, le=100_000)
    decision_period: float = param(LOWER_DT, "time between two lower decisions: Table 1's "
                                   "0.5 s, or Table 3's t_action 0.2 s (more decisions per CAV, "
                                   "and the agents' spans per decision act over less time; "
                                   "docs/design.md, 'The decision period')", "s", gt=0, le=2)

    def __post_init__(self) -> None:
        check_fields(self)
        if len(set(self.nets)) > 1 and self.observation != "local":
            raise FieldError("mix_nets", "several nets need --observation local: the flat "
                             "view has one input per connection of a single junction")
        if self.stopping_inputs and self.observation != "local":
            raise FieldError("stopping_inputs", "needs --observation local: the flat view has "
                             "no place for the ego's own inputs")
        if self.front_hvs and not self.hv_right_of_way:
            raise FieldError("front_hvs", "needs --hv-right-of-way 1: it widens who the CAVs "
                             "give way to")
        if self.hvs_wait_inside and not self.hvs_give_way:
            raise FieldError("hvs_wait_inside", "needs --hvs-give-way 1: it widens which HVs "
                             "give way")
        if self.waiting_credit and self.order_by != "time":
            raise FieldError("waiting_credit", "needs --order-by time: the credit is in "
                             "seconds of the time order")
        learned_method(self.method)  # an unknown name is one line naming the known ones
        reward_scheme(self.rewards)
        for name, (low, high) in (("mix_flows", (0.0, 3600.0)), ("mix_hv_shares", (0.0, 1.0))):
            for value in mix_values(getattr(self, name), name):
                if not (low < value <= high if name == "mix_flows" else low <= value <= high):
                    raise FieldError(name, f"must hold values in "
                                     f"{'(' if name == 'mix_flows' else '['}{low:g}, {high:g}] "
                                     f"(got {value:g})")

    @property
    def mix_size(self) -> int:
        """Scenarios in the training mix (1: one flow and HV share)."""
        return max(1, len(mix_values(self.mix_flows, "mix_flows"))) * \
            max(1, len(mix_values(self.mix_hv_shares, "mix_hv_shares")))

    @property
    def round_size(self) -> int:
        """Episodes that hold every scenario of the mix once, on every net of `mix_nets`."""
        return self.mix_size * max(1, len(self.nets))

    @property
    def nets(self) -> tuple[Path | None, ...]:
        """The nets of `mix_nets` (None: the generated junction); () without a mix."""
        return tuple(None if x.strip() == "default" else Path(x.strip())
                     for x in self.mix_nets.split(",") if x.strip())

    def episode_net(self, episode: int, net: Path | None) -> Path | None:
        """The net of episode `episode` (from 1): the mix's nets in turn, else `net`."""
        nets = self.nets
        return nets[(episode - 1) % len(nets)] if nets else net

    def episode_scenario(self, base: ScenarioConfig, episode: int) -> ScenarioConfig:
        """The scenario of episode `episode` (from 1): with several nets each flow and HV share
        on every net in turn, the flows in turn, and after each round of them the next HV
        share."""
        flows = mix_values(self.mix_flows, "mix_flows") or (base.flow,)
        shares = mix_values(self.mix_hv_shares, "mix_hv_shares") or (base.hv_share,)
        k = (episode - 1) // max(1, len(self.nets))
        return replace(base, flow=flows[k % len(flows)],
                       hv_share=shares[(k // len(flows)) % len(shares)])


def mix_values(text: str, name: str) -> tuple[float, ...]:
    """The numbers of a comma-separated list (empty: none)."""
    try:
        return tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise FieldError(name, f"must be comma-separated numbers (got {text!r})") from None
