"""TD3 updates of N learners at once, every learner's networks stacked on a leading axis.

The update is SB3's ``TD3.train`` (Fujimoto et al. 2018: target policy smoothing, clipped
double-Q, delayed actor and Polyak targets), with the TD3+BC actor loss of
:class:`~auvlab.rl.agents.TD3BC` when ``bc_alpha > 0``. Only the arithmetic is laid out
differently: layer l of the N actors is one (N, in, out) weight tensor, layer l of the 2N
critics (learner i's twin critics at rows 2i and 2i + 1) one (2N, in, out), each layer of all of
them is one ``baddbmm``, and each stack has one fused Adam step. Why: on this 2-core CPU the
paper's networks (actor 3 × 128, critics 2 × 128, batch 64) are so small that an SB3 update is
bound by per-operation overhead, and SB3 runs the four critics of two learners and their
optimisers one by one (`auvlab bench train`: ``td3_updates`` against ``td3_updates/sb3``, the
same run).

The SB3 models stay the record. :class:`StackedTD3` is built from them (weights, target weights,
Adam moments and step, update count), and :meth:`StackedTD3.sync` writes all of it back, so
saving, checkpoints, resuming and acting keep using SB3's objects unchanged. For the same replay
samples and the same target noise, the stacked updates equal SB3's exactly in float64 and to
rounding in float32 (``tests/rl/test_stacked.py``). With one gradient step per call (one
environment and one update per step) it also draws the target noise from torch's
generator in SB3's order (learner by learner), so the random streams are the same; with several
steps per call SB3 draws all steps of learner 0 first, this engine step by step.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import torch as th
from stable_baselines3 import TD3
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from torch import nn

__all__ = ["StackedTD3"]


def _linears(net: nn.Sequential, last: type[nn.Module] | None) -> list[nn.Linear]:
    """The Linear layers of an SB3 MLP (ReLU between them, ``last`` or nothing after)."""
    mods = list(net)
    lin = [m for m in mods if isinstance(m, nn.Linear)]
    acts = [m for m in mods if not isinstance(m, nn.Linear)]
    ok = all(isinstance(a, nn.ReLU) for a in acts[: len(lin) - 1])
    tail = acts[len(lin) - 1:]
    ok = ok and (len(tail) == 0 if last is None else len(tail) == 1 and isinstance(tail[0], last))
    if not ok:
        raise ValueError(f"StackedTD3 needs a ReLU MLP (SB3's default), got {net}")
    return lin


def _mlp(x: th.Tensor, ws: Sequence[th.Tensor], bs: Sequence[th.Tensor], tanh: bool = False
         ) -> th.Tensor:
    """x (M, B, in) -> (M, B, out) through stacked layers: weights (M, in, out), biases
    (M, 1, out), ReLU between them, tanh after."""
    last = len(ws) - 1
    for k, (w, b) in enumerate(zip(ws, bs, strict=True)):
        x = th.baddbmm(b, x, w)
        if k < last:
            x = th.relu(x)
    return th.tanh(x) if tanh else x


class _Batch(NamedTuple):
    """One update's replay samples of every learner, stacked: (N, B, ...)."""

    obs: th.Tensor
    act: th.Tensor
    next_obs: th.Tensor
    reward: th.Tensor
    done: th.Tensor

    @classmethod
    def of(cls, ds: Sequence[ReplayBufferSamples]) -> _Batch:
        if any(d.discounts is not None for d in ds):
            raise ValueError("StackedTD3 does not support n-step samples (discounts)")
        return cls(*(th.stack([getattr(d, f) for d in ds]) for f in (
            "observations", "actions", "next_observations", "rewards", "dones")))


def _to_stack(t: th.Tensor) -> th.Tensor:
    """A module tensor (a Linear weight (out, in) or bias (out,), or an Adam moment of one) in
    the stack's layout: weight (in, out), bias (1, out)."""
    return t.T if t.dim() == 2 else t[None]


def _from_stack(t: th.Tensor, module_dim: int) -> th.Tensor:
    """One net's slice of a stacked tensor back in the module's layout (inverse of
    :func:`_to_stack`; ``module_dim`` 2 for a weight, 1 for a bias)."""
    return t.T if module_dim == 2 else t[0]


class _Stack:
    """M MLPs of one architecture: weights (M, in, out) and biases (M, 1, out) per layer.

    Weights are stored transposed against ``nn.Linear`` so that ``x @ w`` needs no transpose
    and each weight gradient comes out of the backward pass in its parameter's own layout
    (a transposed one would be copied by autograd into that layout at every update).
    """

    def __init__(self, nets: Sequence[Sequence[nn.Linear]], grad: bool) -> None:
        self.layers = [tuple(layer) for layer in zip(*nets, strict=True)]
        self.w = [th.stack([_to_stack(m.weight.detach()) for m in ms]).requires_grad_(grad)
                  for ms in self.layers]
        self.b = [th.stack([_to_stack(m.bias.detach()) for m in ms]).requires_grad_(grad)
                  for ms in self.layers]

    @property
    def params(self) -> list[th.Tensor]:
        """Weights and biases in the modules' own order (w0, b0, w1, b1, ...)."""
        return [t for pair in zip(self.w, self.b, strict=True) for t in pair]

    def modules_params(self, i: int) -> list[nn.Parameter]:
        """Net ``i``'s parameters in the order of :attr:`params`."""
        return [p for ms in self.layers for p in (ms[i].weight, ms[i].bias)]

    def forward(self, x: th.Tensor, tanh: bool = False) -> th.Tensor:
        """x (M, B, in) -> (M, B, out) through every net."""
        return _mlp(x, self.w, self.b, tanh)

    @th.no_grad()
    def write(self) -> None:
        """Copy the stacked values into the modules."""
        for ms, w, b in zip(self.layers, self.w, self.b, strict=True):
            for i, m in enumerate(ms):
                m.weight.copy_(_from_stack(w[i], 2))
                m.bias.copy_(_from_stack(b[i], 1))


def _adam(stack: _Stack, opts: Sequence[th.optim.Optimizer]) -> th.optim.Adam:
    """A fused Adam over ``stack`` with SB3's optimiser settings and its moments and step.

    ``opts[i]`` is learner i's optimiser; it holds nets ``i * per`` to ``(i + 1) * per - 1`` of
    the stack (``per`` = 2 for the twin critics).
    """
    g = opts[0].param_groups[0]
    odd = {k: True for o in opts for k in ("maximize", "capturable", "differentiable",
                                           "decoupled_weight_decay") if o.param_groups[0].get(k)}
    same = ("lr", "betas", "eps", "weight_decay", "amsgrad")
    if odd or any(len(o.param_groups) != 1 or any(o.param_groups[0][k] != g[k] for k in same)
                  for o in opts):
        raise ValueError("StackedTD3 supports one plain Adam param group per optimiser, with the "
                         f"same settings for every learner (got {odd or 'differing groups'})")
    opt = th.optim.Adam(stack.params, lr=g["lr"], betas=g["betas"], eps=g["eps"],
                        weight_decay=g["weight_decay"], amsgrad=g["amsgrad"], fused=True)
    per = len(stack.layers[0]) // len(opts)
    for k, p in enumerate(stack.params):
        states = [opts[j // per].state.get(stack.modules_params(j)[k])
                  for j in range(len(stack.layers[0]))]
        if all(s is None or not s for s in states):
            continue
        if any(s is None or not s for s in states):
            raise ValueError("StackedTD3: the learners' optimisers are at different steps")
        st = {"step": states[0]["step"].detach().clone().to(th.float32)}
        for key in states[0]:
            if key != "step":
                st[key] = th.stack([_to_stack(s[key]) for s in states])
        opt.state[p] = st
    return opt


def _write_adam(stack: _Stack, opt: th.optim.Adam, opts: Sequence[th.optim.Optimizer]) -> None:
    """Write the stacked Adam moments and step back into each learner's own optimiser."""
    per = len(stack.layers[0]) // len(opts)
    for k, p in enumerate(stack.params):
        st = opt.state[p]  # always filled: _FusedStep initialises it
        for j in range(len(stack.layers[0])):
            mp = stack.modules_params(j)[k]
            opts[j // per].state[mp] = {
                key: v.detach().clone() if key == "step" else _from_stack(v[j], mp.dim())
                .detach().clone(memory_format=th.contiguous_format)
                for key, v in st.items()}


class _FusedStep:
    """torch's fused Adam step on ``opt``'s one parameter group, without
    ``Optimizer.step``'s per-call bookkeeping.

    It does what ``torch.optim.adam._fused_adam`` does for CPU tensors of one dtype: add 1 to
    every step count, then one ``aten::_fused_adam_`` call. At these sizes the bookkeeping
    (hooks, profiler ranges, regrouping the tensors) costs more than the fused kernel. The state
    lives in ``opt.state`` as torch keeps it (missing entries are initialised here as torch's
    first step would), so it moves in and out as before. The gradients are cleared after the
    step (``zero_grad``'s set-to-None).
    """

    def __init__(self, opt: th.optim.Adam) -> None:
        g = opt.param_groups[0]
        self.params = list(g["params"])
        self.kw = {"lr": g["lr"], "beta1": g["betas"][0], "beta2": g["betas"][1],
                   "weight_decay": g["weight_decay"], "eps": g["eps"], "amsgrad": g["amsgrad"],
                   "maximize": False, "grad_scale": None, "found_inf": None}
        for p in self.params:
            st = opt.state[p]
            if not st:
                st["step"] = th.zeros((), dtype=th.float32)
                st["exp_avg"] = th.zeros_like(p, memory_format=th.preserve_format)
                st["exp_avg_sq"] = th.zeros_like(p, memory_format=th.preserve_format)
                if g["amsgrad"]:
                    st["max_exp_avg_sq"] = th.zeros_like(p, memory_format=th.preserve_format)
        self.state = [opt.state[p] for p in self.params]

    @th.no_grad()
    def __call__(self) -> None:
        steps = [st["step"] for st in self.state]
        th._foreach_add_(steps, 1)
        th._fused_adam_(self.params, [p.grad for p in self.params],
                        [st["exp_avg"] for st in self.state],
                        [st["exp_avg_sq"] for st in self.state],
                        [st["max_exp_avg_sq"] for st in self.state] if self.kw["amsgrad"] else [],
                        steps, **self.kw)
        for p in self.params:
            p.grad = None


class StackedTD3:
    """The TD3 (or TD3+BC) update of ``models``, stacked; see the module docstring.

    Args:
        models: SB3 TD3 learners with the same spaces, networks and hyper-parameters (they are
            read here and written back by :meth:`sync`).
    """

    def __init__(self, models: Sequence[TD3]) -> None:
        m0 = models[0]
        if any(m._n_updates != m0._n_updates for m in models):
            raise ValueError("StackedTD3: the learners have done different numbers of updates")
        keys = ("gamma", "tau", "policy_delay", "target_policy_noise", "target_noise_clip",
                "bc_alpha")
        if any(getattr(m, k, None) != getattr(m0, k, None) for m in models for k in keys):
            raise ValueError(f"StackedTD3: the learners must share {', '.join(keys)}")
        self.models = list(models)
        self.n = len(models)
        self.n_updates = int(m0._n_updates)
        self.gamma, self.tau, self.delay = float(m0.gamma), float(m0.tau), int(m0.policy_delay)
        self.noise, self.noise_clip = float(m0.target_policy_noise), float(m0.target_noise_clip)
        self.bc_alpha = float(getattr(m0, "bc_alpha", 0.0))
        actors = [_linears(m.actor.mu, nn.Tanh) for m in models]
        actor_targets = [_linears(m.actor_target.mu, nn.Tanh) for m in models]
        critics = [_linears(q, None) for m in models for q in m.critic.q_networks]
        critic_targets = [_linears(q, None) for m in models for q in m.critic_target.q_networks]
        if len(critics) != 2 * self.n:
            raise ValueError("StackedTD3 needs SB3's twin critics (n_critics=2)")
        self.actor, self.critic = _Stack(actors, True), _Stack(critics, True)
        self.actor_target, self.critic_target = _Stack(actor_targets, False), _Stack(
            critic_targets, False)
        self.actor_opt = _adam(self.actor, [m.actor.optimizer for m in models])
        self.critic_opt = _adam(self.critic, [m.critic.optimizer for m in models])
        self._actor_step, self._critic_step = _FusedStep(self.actor_opt), _FusedStep(
            self.critic_opt)
        # critic 0 of each learner (rows 0, 2, ...), detached: the actor loss needs no critic
        # gradient; views, so they see every in-place optimiser and Polyak step
        self._q1 = ([w.detach()[0::2] for w in self.critic.w],
                    [b.detach()[0::2] for b in self.critic.b])

    def _q(self, stack: _Stack, obs: th.Tensor, act: th.Tensor) -> th.Tensor:
        """Both critics of every learner: (N, B, D), (N, B, A) -> (N, 2, B, 1)."""
        x = th.cat((obs, act), dim=2)
        x = x.unsqueeze(1).expand(-1, 2, -1, -1).reshape(2 * self.n, *x.shape[1:])
        return stack.forward(x).reshape(self.n, 2, *x.shape[1:2], 1)

    def train(self, gradient_steps: int, batch_size: int) -> dict[str, list[float]]:
        """``gradient_steps`` updates of every learner, each on its own buffer's samples.

        Returns:
            ``critic_loss`` and (if an actor update happened) ``actor_loss``: each learner's
            mean over the steps, as SB3 logs them.
        """
        critic_losses: list[th.Tensor] = []
        actor_losses: list[th.Tensor] = []
        for _ in range(gradient_steps):
            self.n_updates += 1
            batch = _Batch.of([m.replay_buffer.sample(batch_size)  # type: ignore[union-attr]
                               for m in self.models])
            per = self.critic_loss(batch)
            per.sum().backward(inputs=self.critic.params)
            self._critic_step()
            critic_losses.append(per.detach())
            if self.n_updates % self.delay == 0:
                per = self.actor_loss(batch)
                # gradients of the actors only (SB3 also fills the critics', then zeroes them);
                # backward, not autograd.grad: it gives each .grad its parameter's layout, which
                # the fused Adam reads as flat memory
                per.sum().backward(inputs=self.actor.params)
                self._actor_step()
                actor_losses.append(per.detach())
                with th.no_grad():
                    for src, dst in ((self.critic, self.critic_target),
                                     (self.actor, self.actor_target)):
                        th._foreach_mul_(dst.params, 1 - self.tau)
                        th._foreach_add_(dst.params, src.params, alpha=self.tau)
        for m in self.models:
            m._n_updates = self.n_updates
        out = {"critic_loss": th.stack(critic_losses).mean(dim=0).tolist()} if critic_losses \
            else {}
        if actor_losses:
            out["actor_loss"] = th.stack(actor_losses).mean(dim=0).tolist()
            self.actor.write()  # the SB3 actors act between updates
        return out

    def critic_loss(self, batch: _Batch) -> th.Tensor:
        """(N,) each learner's TD3 critic loss: the sum of both critics' mean squared errors to
        the clipped double-Q target with smoothed target actions (noise drawn from torch's
        generator learner by learner in the actions' shape, as SB3 draws it)."""
        with th.no_grad():
            noise = th.empty_like(batch.act)
            for i in range(self.n):
                noise[i].normal_(0, self.noise)
            noise = noise.clamp(-self.noise_clip, self.noise_clip)
            a2 = (self.actor_target.forward(batch.next_obs, tanh=True) + noise).clamp(-1, 1)
            q2 = self._q(self.critic_target, batch.next_obs, a2).min(dim=1).values
            y = batch.reward + (1 - batch.done) * self.gamma * q2
        q = self._q(self.critic, batch.obs, batch.act)
        return (q - y.unsqueeze(1)).square().mean(dim=(2, 3)).sum(1)

    def actor_loss(self, batch: _Batch) -> th.Tensor:
        """(N,) each learner's actor loss: -Q1(s, pi(s)), or TD3+BC's
        -lambda Q1(s, pi(s)) + |pi(s) - a|^2 with lambda = bc_alpha / mean|Q1|."""
        pi = self.actor.forward(batch.obs, tanh=True)
        q1 = _mlp(th.cat((batch.obs, pi), dim=2), *self._q1)
        if not self.bc_alpha:
            return -q1.mean(dim=(1, 2))
        lam = self.bc_alpha / q1.detach().abs().mean(dim=(1, 2), keepdim=True).clamp_min(1e-6)
        return -(lam * q1).mean(dim=(1, 2)) + (pi - batch.act).square().mean(dim=(1, 2))

    def sync(self) -> None:
        """Write weights, targets, Adam states and the update count back into the models."""
        for s in (self.actor, self.critic, self.actor_target, self.critic_target):
            s.write()
        _write_adam(self.actor, self.actor_opt, [m.actor.optimizer for m in self.models])
        _write_adam(self.critic, self.critic_opt, [m.critic.optimizer for m in self.models])
        for m in self.models:
            m._n_updates = self.n_updates
