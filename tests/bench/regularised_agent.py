"""A regulariser capbench does not ship, written outside the package as a researcher would: one Definition
(half of SAC's log pi plus a quadratic action cost) and a RegularisedSAC subclass that names it. Named by its
class (``tests.bench.regularised_agent:QuadraticSAC``) or by a factory annotated with it, the harness trains
it as a population, as it trains the built-ins."""

from dataclasses import dataclass

from algos import SAC
from algos.sac import Entropy


@dataclass(frozen=True)
class Quadratic(Entropy):
    coef_name = "quad_coef"

    def cost(self, u, mean, std, actions, marginal):
        return 0.5 * super().cost(u, mean, std, actions, marginal) + (actions**2).sum(dim=-1, keepdim=True)


class QuadraticSAC(SAC):
    @property
    def definition(self):
        return Quadratic()


def make_agent(env, seed=0, **overrides) -> QuadraticSAC:
    return QuadraticSAC("MlpPolicy", env, seed=seed, **overrides)


def make_unannotated(env, seed=0, **overrides):
    """The same agent from a factory that does not say what it builds: the harness cannot know before it runs
    it, so it takes the per-job path."""
    return QuadraticSAC("MlpPolicy", env, seed=seed, **overrides)
