"""HARL's decision process driven by a rule instead of its networks: what the expected
reservation table's clash signal is worth without learning (docs/design.md, "The table's own
rule"; measured in docs/results-learning.md).

    harl-aim evaluate --method examples.table_rule:TableRule --flow 900 --hv-share 0.2 --out DIR
    harl-aim compare --methods examples.table_rule:TableRule --checkpoint \
        examples.table_rule:TableRule=POLICY --flows 900 --hv-share 0.2 --seeds 3 --out DIR

(run from the repository's root, so that `examples` imports). With `TableRule`, every CAV
that the expected reservation table says clashes (it asks for a slot an earlier-assigned
vehicle holds) gets the strongest braking its agents can ask for: upper action 0 and lower
action -0.55 m/s per decision (1.1 m/s^2 at 0.5 s, the paper's Table 1). Every other CAV gets
the strongest acceleration: 2.0 and +0.4. The rest is `harl`'s: zones, table, HOLD rule,
decision period and composition of the actions, taken from the policy file (`--checkpoint`;
the shipped `harl` policy by default), whose networks are loaded and never called.
`RollingTableRule` is the `roll` rule (docs/design.md, "Rolling to the line"): a clashing CAV
keeps rolling towards its line at the highest speed from which it can still stop before it,
and goes on once past it.

Where this rule, which brakes as soon as the table sees a clash, collides as often as a learned
policy, the table's signal is what falls short, not the learning; where it is safe, a policy
has a signal to learn from.
"""

from __future__ import annotations

from typing import ClassVar

from harl_aim.control.base import NO_COMMAND, Command
from harl_aim.control.learned import LearnedController
from harl_aim.sim.snapshot import Snapshot


class TableRule(LearnedController):
    """Brake as hard as HARL's agents can when the table says a CAV clashes; else speed up."""

    policy_method: ClassVar[str] = "harl"
    rule: ClassVar[str] = "stop"
    """Which of the table's rules drives (`DecisionProcess.table_rule`)."""

    def act(self, snap: Snapshot) -> Command:
        outcomes = self.clock.feed(snap)
        if outcomes is None:
            return NO_COMMAND
        self.outcomes = outcomes
        return Command(*self.process.decide(lambda b: self.process.table_rule(b, self.rule)))


class RollingTableRule(TableRule):
    """Keep a clashing CAV rolling towards its line at the highest speed from which it can
    still stop before it; else speed up (the rule `train --rule roll` teaches)."""

    rule: ClassVar[str] = "roll"
