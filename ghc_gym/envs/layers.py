"""The action layers by name, and the constructor the envs build theirs with.

======================  ==============================================  =========================
``action=``             layer                                           module
======================  ==============================================  =========================
``"priorities"``        :class:`~ghc_gym.envs.action_layers.PriorityLayer`      priority layers
``"priority_rates"``    :class:`~ghc_gym.envs.action_layers.PriorityRateLayer`  priority layers
``"hierarchies"``       :class:`~ghc_gym.envs.action_layers.HierarchyLayer`     priority layers
``"torque"``            :class:`~ghc_gym.envs.direct_layers.TorqueLayer`        direct layers
``"joint_target"``      :class:`~ghc_gym.envs.direct_layers.JointTargetLayer`   direct layers
``"task_target"``       :class:`~ghc_gym.envs.direct_layers.TaskTargetLayer`    direct layers
======================  ==============================================  =========================
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ghc_gym.envs.action_layers import (
    ActionContext,
    ActionLayer,
    HierarchyLayer,
    PriorityLayer,
    PriorityRateLayer,
)
from ghc_gym.envs.direct_layers import JointTargetLayer, TaskTargetLayer, TorqueLayer
from ghc_gym.envs.validation import check_choice

__all__ = ["ACTION_LAYERS", "ACTION_MODES", "DIRECT_LAYERS", "make_action_layer", "resolve_action"]

#: The built-in layers by name.
ACTION_LAYERS: dict[str, type[ActionLayer]] = {
    layer.name: layer
    for layer in (
        PriorityLayer,
        PriorityRateLayer,
        HierarchyLayer,
        TorqueLayer,
        JointTargetLayer,
        TaskTargetLayer,
    )
}

#: The names of the layers that do not choose priorities.
DIRECT_LAYERS = (TorqueLayer.name, JointTargetLayer.name, TaskTargetLayer.name)

#: The ``-v1`` names of the priority layers (``action_mode=``), and the layers they select.
ACTION_MODES = {"alpha": "priorities", "alpha_rate": "priority_rates"}


def resolve_action(action: str | type[ActionLayer], action_mode: str | None) -> str | type[ActionLayer]:
    """``action``, or the layer a ``-v1`` ``action_mode`` names (which must not contradict it)."""
    if action_mode is None:
        return action
    check_choice("action_mode", action_mode, tuple(ACTION_MODES))
    if action != "priorities" and action != ACTION_MODES[action_mode]:
        raise ValueError(f"action_mode={action_mode!r} contradicts action={action!r}; give one")
    return ACTION_MODES[action_mode]


def make_action_layer(
    action: str | type[ActionLayer],
    context: ActionContext,
    default_hierarchies: Sequence[str] | None = None,
    action_options: dict[str, Any] | None = None,
    **options: Any,
) -> ActionLayer:
    """The layer ``action`` (a name of :data:`ACTION_LAYERS` or an :class:`ActionLayer` subclass).

    Options given as None are left out (the layer's defaults apply); ``default_hierarchies`` are
    the hierarchy layer's choices when ``hierarchies`` is not given (an env's own);
    ``action_options`` are further options of the layer (those without an env argument of their
    own, such as the PD gains), which may not repeat one of ``options``.

    Raises:
        TypeError: ``action`` is neither; an option the layer does not take; ``action_options``
            is not a dict of options.
        ValueError: an unknown name, or a bad option value.
    """
    if isinstance(action, type) and issubclass(action, ActionLayer):
        cls = action
    elif isinstance(action, str):
        check_choice("action", action, sorted(ACTION_LAYERS))
        cls = ACTION_LAYERS[action]
    else:
        raise TypeError(
            f"action must be one of {sorted(ACTION_LAYERS)} or an ActionLayer subclass, got {action!r}"
        )
    options = {k: v for k, v in options.items() if v is not None}
    extra = {} if action_options is None else action_options
    if not isinstance(extra, dict) or not all(isinstance(k, str) for k in extra):
        raise TypeError(f"action_options must be a dict of option names to values, got {action_options!r}")
    twice = sorted(set(extra) & set(options))
    if twice:
        raise ValueError(
            f"action_options must not repeat {twice}, given as arguments of their own (or registered by "
            "the env id); give each once"
        )
    options.update(extra)
    if cls is HierarchyLayer and "hierarchies" not in options and default_hierarchies is not None:
        options["hierarchies"] = list(default_hierarchies)
    return cls(context, **options)
