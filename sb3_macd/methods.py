"""One home per method: its name, its label in tables, the communication the network runs, and the settings only
it reads. Configs, the command line, the tables and the fairness rule read this registry; a new method is one
:class:`Method` passed to :func:`register` plus its config (``sb3_macd/configs/<env>_<name>.yaml``).

Torch-free, so that the command lines' ``--help`` lists the methods without loading the library.
"""

from __future__ import annotations

from dataclasses import dataclass, field

#: what the policy's trunk can do between agents (:class:`sb3_macd.nn.extractor.MACDFeaturesExtractor`): MACD-RL's
#: filtered attention, attention over everyone in communication range, over all agents, or nothing (self-loops)
COMM_MODES = ("cdn", "range", "full", "none")


@dataclass(frozen=True)
class Method:
    """A method as configs (``method: <name>``) and tables know it.

    :param name: the config's and the command line's name
    :param label: how tables and figures write it
    :param comm: the network's communication mode, one of :data:`COMM_MODES`
    :param policy_settings: ``policy_kwargs`` only this method reads (two methods' configs may differ there)
    :param algo_settings: ``algo_kwargs`` only this method reads
    """

    name: str
    label: str
    comm: str
    policy_settings: frozenset[str] = field(default_factory=frozenset)
    algo_settings: frozenset[str] = field(default_factory=frozenset)

    def __post_init__(self) -> None:
        if self.comm not in COMM_MODES:
            raise ValueError(f"method {self.name!r}: unknown comm mode {self.comm!r}; expected one of {COMM_MODES}")


MACD = Method(
    "macd",
    "MACD-RL",
    "cdn",
    policy_settings=frozenset({"tau", "edge_fn", "edge_threshold", "kl_norm", "detach_kl", "cognition_dim"}),
    algo_settings=frozenset(
        {
            "cd_coef",
            "cd_kl_weight",
            "comm_coef",
            "target_kept_fraction",
            "target_messages",
            "lagrange_lr",
            "lagrange_kp",
            "tau_final",
            "cost_through_kl",
            "store_edge_noise",
            "store_cognition_noise",
            "separate_gate_clip",
        }
    ),  # fmt: skip
)
#: name -> Method, in the order tables show them
REGISTRY: dict[str, Method] = {}
#: name -> comm mode (a live view of :data:`REGISTRY`, what configs and models read)
COMM_BY_METHOD: dict[str, str] = {}
#: the settings some method reads alone: the fairness rule lets configs differ there, and nowhere else
OWN_POLICY_SETTINGS: set[str] = set()
OWN_ALGO_SETTINGS: set[str] = set()


def register(method: Method) -> Method:
    """Add ``method`` (or replace the one of that name): configs, tables and the fairness rule know it at once."""
    REGISTRY[method.name] = method
    COMM_BY_METHOD[method.name] = method.comm
    OWN_POLICY_SETTINGS.update(method.policy_settings)
    OWN_ALGO_SETTINGS.update(method.algo_settings)
    return method


def unregister(name: str) -> None:
    """Remove method ``name`` (a plug-in's, or a test's toy method)."""
    REGISTRY.pop(name, None)
    COMM_BY_METHOD.pop(name, None)
    OWN_POLICY_SETTINGS.clear()
    OWN_ALGO_SETTINGS.clear()
    for method in REGISTRY.values():
        OWN_POLICY_SETTINGS.update(method.policy_settings)
        OWN_ALGO_SETTINGS.update(method.algo_settings)


def label(name: str) -> str:
    """The tables' label of method ``name`` (the name itself for an unknown one)."""
    return REGISTRY[name].label if name in REGISTRY else name


for _method in (
    MACD,
    Method("transfer", "TRANSFER", "range"),
    Method("full", "attention over all", "full"),
    Method("none", "no communication", "none"),
):
    register(_method)
