"""A faster drop-in for SB3's ``SAC.train``: the same SAC update with fewer Python-level tensor operations.

:func:`fast_train` (or :class:`FastSAC`, a ``SAC`` whose ``train`` calls it) runs, for each of ``gradient_steps``
steps, exactly the maths and order of operations of ``stable_baselines3.sac.SAC.train`` (SB3 2.x):

1. Sample a minibatch (s, a, r, s', d) of ``batch_size`` transitions: ``np.random.randint(0, n, batch_size)``
   from numpy's global RNG, as SB3's ``ReplayBuffer.sample`` draws it, with d = done · (1 − timeout).
2. Actor on s: u = μ_φ(s) + σ_φ(s) ⊙ ε, ε ~ N(0, I) (one ``normal_`` draw of torch's RNG, as
   ``Normal.rsample``), ã = tanh(u), log π(ã|s) = Σ_j [−(u−μ)²/(2σ²) − log σ − log √(2π)] − Σ_j log(1 − ã² + 1e−6),
   with log σ clamped to [−20, 2].
3. Entropy coefficient (learnt α): α = exp(log α) *before* this step's update;
   J(log α) = −mean(log α · (log π(ã|s) + H̄)) with H̄ the target entropy; one Adam step on log α.
4. Soft target: y = r + (1 − d) · γ_i · (min_k Q̄_k(s', a') − α · log π(a'|s')), a' ~ π(·|s') (a second ε draw),
   without gradients, Q̄_k the target critics; γ_i is the transition's own discount (the buffer's ``discounts``:
   γᵏ for a k-step decision transition, :mod:`~guapo_robosuite.sac.replay`; γ for a plain ReplayBuffer).
5. Critic: J_Q = ½ Σ_k mean((Q_k(s, a) − y)²); one Adam step on the critics.
6. Actor: J_π = mean(α · log π(ã|s) − min_k Q_k(s, ã)) with the critics *after* step 5; one Adam step on the actor.
7. Every ``target_update_interval``-th gradient step of the call (SB3 counts ``gradient_step`` within the call):
   Polyak θ̄ ← (1 − τ) θ̄ + τ θ for the target critics (``mul_`` then ``add_``, as ``polyak_update``).

What is faster, at identical maths:

* gradients by ``torch.autograd.grad`` with respect to exactly the parameters each optimiser updates: the actor
  loss no longer computes the (discarded) weight gradients of both critics, the largest saving;
* one fused Adam kernel per optimiser (``torch._fused_adam_``) on the optimiser's own state tensors
  (``exp_avg``, ``exp_avg_sq``, ``step``) instead of ``Optimizer.step`` and its per-parameter Python loop;
  ``fused_adam=False`` keeps torch's reference single-tensor Adam (``Optimizer.step``);
* Polyak update with two ``torch._foreach_*`` calls instead of a Python loop over tensors;
* the minibatch gathered with ``torch.index_select`` straight from zero-copy torch views of the replay arrays into
  pre-allocated tensors (SB3: numpy fancy indexing, then a second copy by ``th.tensor``);
* the actor and critic forwards written out (no ``torch.distributions.Normal`` object with its argument checks,
  no SB3 distribution bookkeeping), the same tensor expressions in the same order;
* glibc's allocator told to keep freed memory (:func:`tune_glibc_malloc`, once, on the first call): by default
  every 256×256 float32 activation (256 KiB, above glibc's 128 KiB mmap threshold) was a fresh ``mmap`` whose
  pages fault in on first touch, ~150 minor page faults per update; with the thresholds raised there are ~1 and
  the update is 15–25 % faster (this helps any torch code in the process, SB3's update included);
* the SB3 logger still receives the same keys (``train/actor_loss``, ``train/critic_loss``, ``train/ent_coef``,
  ``train/ent_coef_loss``, ``train/learning_rate``, ``train/n_updates``), means over the call's gradient steps.

The SAC object is not modified: parameters, optimisers, their ``state_dict``s, ``log_ent_coef``,
``_n_updates`` and the RNG streams (numpy's for sampling, torch's for ε) are the ones SB3 uses, so checkpoints
written by either update load into the other and a run can switch between them. With ``fused_adam=False`` the
update is bit-identical to SB3's; the fused kernel rounds differently (parameters agree to ~1e-7 after a few
updates, tests/test_fast_sac.py). Unsupported set-ups (gSDE, image / dict observations, a shared or non-flatten
features extractor, n-step or memory-optimised replay, VecNormalize, a non-Adam optimiser, AMSGrad) fall back to
``SAC.train`` itself, see :func:`fast_train_unsupported_reason`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import torch
import torch.nn.functional as F
from stable_baselines3 import SAC
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.torch_layers import FlattenExtractor
from stable_baselines3.sac.policies import LOG_STD_MAX, LOG_STD_MIN
from torch import Tensor

from guapo_robosuite.compat import (
    foreach_add_,
    foreach_mul_,
    fused_adam_,
    n_updates,
    set_n_updates,
    update_learning_rate,
    vec_normalize_env,
)
from guapo_robosuite.sac.batch_views import views_of
from guapo_robosuite.sac.replay import ExecutedActionReplayBuffer

__all__ = ["FastSAC", "fast_train", "fast_train_unsupported_reason", "tune_glibc_malloc"]

#: log √(2π), the Gaussian log-density constant (as ``torch.distributions.Normal.log_prob`` writes it).
_LOG_SQRT_2PI = math.log(math.sqrt(2 * math.pi))
#: SB3's ``SquashedDiagGaussianDistribution.epsilon`` in log(1 − tanh(u)² + ε).
_SQUASH_EPS = 1e-6


_MALLOC_TUNED = False
#: glibc ``mallopt`` parameters: M_TRIM_THRESHOLD, M_MMAP_THRESHOLD.
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3


def tune_glibc_malloc(mmap_threshold: int = 64 << 20, trim_threshold: int = 256 << 20) -> bool:
    """Raise glibc's mmap and trim thresholds so torch's freed buffers are reused, not unmapped and faulted back.

    Process-wide and idempotent (the first call applies it); a no-op returning False where glibc is not the C
    library. Freed memory up to ``trim_threshold`` bytes stays with the process instead of returning to the OS.
    """
    global _MALLOC_TUNED
    if _MALLOC_TUNED:
        return True
    import ctypes
    import ctypes.util
    import platform

    if platform.system() != "Linux" or platform.libc_ver()[0] != "glibc":
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        ok = bool(libc.mallopt(_M_MMAP_THRESHOLD, int(mmap_threshold))) and bool(
            libc.mallopt(_M_TRIM_THRESHOLD, int(trim_threshold))
        )
    except (OSError, AttributeError):
        return False
    _MALLOC_TUNED = ok
    return ok


def fast_train_unsupported_reason(model: SAC) -> str | None:
    """Why :func:`fast_train` would fall back to ``SAC.train`` for ``model``, or None when it runs the fast path."""
    for check in (_replay_reason, _policy_reason, _batch_reason, _optimizer_reason):
        reason = check(model)
        if reason is not None:
            return reason
    return None


def _replay_reason(model: SAC) -> str | None:
    """The fast path samples a plain (or executed-action) ReplayBuffer of one-step rows itself."""
    buffer = model.replay_buffer
    if not isinstance(buffer, ReplayBuffer) or type(buffer).sample is not ReplayBuffer.sample:
        return "the replay buffer is not a plain ReplayBuffer (custom sample, dict observations or n-step)"
    if type(buffer)._get_samples is not ReplayBuffer._get_samples and type(buffer) is not ExecutedActionReplayBuffer:
        return "the replay buffer overrides _get_samples"
    if buffer.optimize_memory_usage:
        return "optimize_memory_usage replay"
    return None


def _policy_reason(model: SAC) -> str | None:
    """The fast path runs the actor and critics on raw, unnormalised, flattened observations without gSDE."""
    if vec_normalize_env(model) is not None:
        return "VecNormalize"
    if model.use_sde:
        return "gSDE"
    if model.policy.share_features_extractor:
        return "shared features extractor"
    if not isinstance(model.actor.features_extractor, FlattenExtractor) or not isinstance(
        model.critic.features_extractor, FlattenExtractor
    ):
        return "a features extractor other than FlattenExtractor"
    return None


def _batch_reason(model: SAC) -> str | None:
    """The fast path reads float32 replay arrays as tensors and keeps no batch-norm statistics."""
    buffer = model.replay_buffer
    for name in ("observations", "actions", "next_observations", "rewards", "dones", "timeouts"):
        if getattr(buffer, name).dtype != np.float32:
            return f"replay array {name!r} is not float32"
    if len(model.batch_norm_stats) or len(model.batch_norm_stats_target):
        return "batch-norm statistics in the critic"
    return None


def _optimizer_reason(model: SAC) -> str | None:
    """The fast path's own Adam step is that of a one-group plain ``torch.optim.Adam`` with a float learning rate."""
    optimizers = [model.actor.optimizer, model.critic.optimizer]
    if model.ent_coef_optimizer is not None:
        optimizers.append(model.ent_coef_optimizer)
    for opt in optimizers:
        if type(opt) is not torch.optim.Adam or len(opt.param_groups) != 1:
            return "an optimiser other than a one-group torch.optim.Adam"
        g = opt.param_groups[0]
        if g["amsgrad"] or g["maximize"] or g.get("decoupled_weight_decay", False) or g["differentiable"]:
            return "Adam with amsgrad / maximize / decoupled weight decay / differentiable"
        if g["capturable"] or isinstance(g["lr"], Tensor):
            return "capturable Adam or a tensor learning rate"
    if model.ent_coef_optimizer is not None and model.log_ent_coef is None:
        return "an entropy optimiser without log_ent_coef"
    return None


# ------------------------------------------------------------------------------------------------
# the pieces of the update
# ------------------------------------------------------------------------------------------------
def _actor_sample(model: SAC, obs: Tensor) -> tuple[Tensor, Tensor]:
    """(ã (B, A), log π(ã|s) (B,)) as ``Actor.action_log_prob``: the same expressions in the same order."""
    actor = model.actor
    latent = actor.latent_pi(obs)  # FlattenExtractor on (B, obs_dim) is the identity
    mean = actor.mu(latent)
    log_std_layer = actor.log_std  # nn.Linear without gSDE (gSDE falls back to SAC.train)
    assert isinstance(log_std_layer, torch.nn.Module)
    log_std = torch.clamp(log_std_layer(latent), LOG_STD_MIN, LOG_STD_MAX)
    std = log_std.exp()  # SB3: ones_like(mean) * exp(log_std), the same values
    eps = torch.empty_like(mean).normal_()  # Normal.rsample's draw
    gaussian = mean + eps * std
    action = torch.tanh(gaussian)
    var = std**2
    log_prob = (-((gaussian - mean) ** 2) / (2 * var) - std.log() - _LOG_SQRT_2PI).sum(dim=1)
    log_prob = log_prob - torch.sum(torch.log(1 - action**2 + _SQUASH_EPS), dim=1)
    return action, log_prob


def _q_values(q_networks: Sequence[torch.nn.Module], obs: Tensor, actions: Tensor) -> list[Tensor]:
    """[Q_k(s, a) (B, 1)] as ``ContinuousCritic.forward`` (one concatenation shared by the critics)."""
    x = torch.cat([obs, actions], dim=1)
    return [q(x) for q in q_networks]


def _min_q(qs: list[Tensor]) -> Tensor:
    """min_k Q_k, (B, 1) (``th.min(th.cat(qs, 1), 1, keepdim=True)`` of SB3; min is exact, so the same values)."""
    if len(qs) == 2:
        return torch.minimum(qs[0], qs[1])
    return torch.cat(qs, dim=1).amin(dim=1, keepdim=True)


def _adam_state(opt: torch.optim.Optimizer, params: list[Tensor]) -> tuple[list[Tensor], list[Tensor], list[Tensor]]:
    """The optimiser's (exp_avg, exp_avg_sq, step) tensors, created as ``Adam._init_group`` does on first use."""
    exp_avgs, exp_avg_sqs, steps = [], [], []
    for p in params:
        state = opt.state[p]
        if len(state) == 0:
            state["step"] = torch.tensor(0.0, dtype=torch.float32)
            state["exp_avg"] = torch.zeros_like(p, memory_format=torch.preserve_format)
            state["exp_avg_sq"] = torch.zeros_like(p, memory_format=torch.preserve_format)
        exp_avgs.append(state["exp_avg"])
        exp_avg_sqs.append(state["exp_avg_sq"])
        steps.append(state["step"])
    return exp_avgs, exp_avg_sqs, steps


def _adam_step(opt: torch.optim.Optimizer, params: list[Tensor], grads: Sequence[Tensor], fused: bool) -> None:
    """One Adam step of ``opt`` on ``params`` with ``grads``: fused kernel, or torch's own ``opt.step()``."""
    if not fused:
        for p, g in zip(params, grads, strict=True):
            p.grad = g
        opt.step()
        return
    group = opt.param_groups[0]
    exp_avgs, exp_avg_sqs, steps = _adam_state(opt, params)
    beta1, beta2 = group["betas"]
    foreach_add_(steps, 1)
    fused_adam_(params, grads, exp_avgs, exp_avg_sqs, steps, lr=float(group["lr"]), beta1=float(beta1),
                beta2=float(beta2), weight_decay=float(group["weight_decay"]), eps=float(group["eps"]))


def fast_train(model: SAC, gradient_steps: int, batch_size: int = 64, *, fused_adam: bool = True) -> None:
    """``gradient_steps`` SAC updates of ``model`` on minibatches of ``batch_size``: ``SAC.train``'s maths, faster.

    Drop-in for ``model.train(gradient_steps, batch_size)`` (see the module docstring for the maths and what
    differs in the implementation). ``fused_adam=False`` uses torch's reference Adam step and is then bit-identical
    to SB3's update. Falls back to ``SAC.train`` when :func:`fast_train_unsupported_reason` names a reason.
    """
    if fast_train_unsupported_reason(model) is not None:
        SAC.train(model, gradient_steps, batch_size)
        return
    if not _MALLOC_TUNED:
        tune_glibc_malloc()
    model.policy.set_training_mode(True)
    actor_opt, critic_opt, ent_opt = model.actor.optimizer, model.critic.optimizer, model.ent_coef_optimizer
    optimizers = [actor_opt, critic_opt] + ([ent_opt] if ent_opt is not None else [])
    update_learning_rate(model, optimizers)  # SB3: logs train/learning_rate, sets lr

    buffer = model.replay_buffer
    assert isinstance(buffer, ReplayBuffer)
    views = views_of(buffer, float(model.gamma))
    actor_params: list[Tensor] = list(actor_opt.param_groups[0]["params"])
    critic_params: list[Tensor] = list(critic_opt.param_groups[0]["params"])
    q_nets = list(model.critic.q_networks)
    q_targets = list(model.critic_target.q_networks)
    target_params: list[Tensor] = list(model.critic_target.parameters())
    source_params: list[Tensor] = list(model.critic.parameters())
    log_ent_coef = model.log_ent_coef if ent_opt is not None else None
    target_entropy = float(model.target_entropy) if log_ent_coef is not None else 0.0
    tau = float(model.tau)
    n_envs = buffer.n_envs

    ent_coef_losses: list[Tensor] = []
    ent_coefs: list[Tensor] = []
    actor_losses: list[Tensor] = []
    critic_losses: list[Tensor] = []
    for gradient_step in range(gradient_steps):
        upper = buffer.buffer_size if buffer.full else buffer.pos
        inds = np.random.randint(0, upper, size=batch_size)  # SB3's draw (numpy's global RNG)
        if n_envs > 1:
            inds = inds * n_envs + np.random.randint(0, high=n_envs, size=(batch_size,))
        # (with one env SB3's randint(0, 1) returns zeros without consuming the RNG)
        batch = views.sample(torch.from_numpy(inds))
        obs, next_obs = batch.observations, batch.next_observations
        dones = batch.dones * (1 - batch.timeouts)

        actions_pi, log_prob = _actor_sample(model, obs)
        log_prob = log_prob.reshape(-1, 1)

        if log_ent_coef is not None:
            assert ent_opt is not None
            ent_coef = torch.exp(log_ent_coef.detach())
            ent_coef_loss = -(log_ent_coef * (log_prob + target_entropy).detach()).mean()
            ent_coef_losses.append(ent_coef_loss.detach())
        else:
            ent_coef = model.ent_coef_tensor
        ent_coefs.append(ent_coef)
        if log_ent_coef is not None:
            assert ent_opt is not None
            (g_ent,) = torch.autograd.grad(ent_coef_loss, [log_ent_coef])
            _adam_step(ent_opt, [log_ent_coef], [g_ent], fused_adam)

        with torch.no_grad():
            next_actions, next_log_prob = _actor_sample(model, next_obs)
            next_q = _min_q(_q_values(q_targets, next_obs, next_actions))
            next_q = next_q - ent_coef * next_log_prob.reshape(-1, 1)
            target_q = batch.rewards + (1 - dones) * batch.discounts * next_q

        current_q = _q_values(q_nets, obs, batch.actions)
        critic_loss = 0.5 * sum(F.mse_loss(q, target_q) for q in current_q)
        assert isinstance(critic_loss, Tensor)
        critic_losses.append(critic_loss.detach())
        critic_grads = torch.autograd.grad(critic_loss, critic_params)
        _adam_step(critic_opt, critic_params, critic_grads, fused_adam)

        min_qf_pi = _min_q(_q_values(q_nets, obs, actions_pi))
        actor_loss = (ent_coef * log_prob - min_qf_pi).mean()
        actor_losses.append(actor_loss.detach())
        actor_grads = torch.autograd.grad(actor_loss, actor_params)  # no weight gradients for the critics
        _adam_step(actor_opt, actor_params, actor_grads, fused_adam)

        if gradient_step % model.target_update_interval == 0:
            with torch.no_grad():
                foreach_mul_(target_params, 1 - tau)
                foreach_add_(target_params, source_params, alpha=tau)

    set_n_updates(model, n_updates(model) + gradient_steps)
    logger = model.logger
    logger.record("train/n_updates", n_updates(model), exclude="tensorboard")
    logger.record("train/ent_coef", _mean(ent_coefs))
    logger.record("train/actor_loss", _mean(actor_losses))
    logger.record("train/critic_loss", _mean(critic_losses))
    if ent_coef_losses:
        logger.record("train/ent_coef_loss", _mean(ent_coef_losses))


def _mean(values: list[Tensor]) -> float:
    """Mean of scalar tensors as ``np.mean`` of their ``.item()`` (float64), one ``.item()`` per value."""
    return float(np.mean([v.item() for v in values])) if values else float("nan")


class FastSAC(SAC):
    """SB3 ``SAC`` whose :meth:`train` is :func:`fast_train` (same maths, same state dicts; see the module).

    ``fused_adam`` (class attribute, default True) selects the fused Adam kernel or torch's reference step.
    """

    fused_adam: bool = True

    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        fast_train(self, gradient_steps, batch_size, fused_adam=self.fused_adam)
