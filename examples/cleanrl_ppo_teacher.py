"""PPO in one file, in the style of CleanRL (plain PyTorch, no stable-baselines3), taught by a
utsd teacher.

The teacher chooses the sequence of training environments: every B student steps a
validation pass measures the greedy policy on the validation set, the teacher is told the
scores and sets the next θ, until the student is competent or H environments are trained.
The lines that are utsd's end in ``# utsd``; the rest is an ordinary PPO with discrete actions.

    python examples/cleanrl_ppo_teacher.py --domain bitflip --teacher dr --seed 0
    python examples/cleanrl_ppo_teacher.py --teacher results/.../checkpoints   # a trained one
    python examples/cleanrl_ppo_teacher.py --tiny          # seconds (or UTSD_TINY=1): for tests
"""

from __future__ import annotations

import argparse
import os

import numpy as np
import torch
from torch import nn
from torch.distributions import Categorical

from utsd.integrations import TeacherVecEnv  # utsd


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--domain", default="bitflip", help="environment family [bitflip]")
    p.add_argument("--teacher", default="dr", help="teacher name or checkpoint [dr]")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--num-envs", type=int, default=8)
    p.add_argument("--num-steps", type=int, default=64, help="steps per env per rollout")
    p.add_argument("--learning-rate", type=float, default=1e-3)
    p.add_argument("--gamma", type=float, default=0.99)
    p.add_argument("--gae-lambda", type=float, default=0.95)
    p.add_argument("--num-minibatches", type=int, default=4)
    p.add_argument("--update-epochs", type=int, default=4)
    p.add_argument("--clip-coef", type=float, default=0.2)
    p.add_argument("--ent-coef", type=float, default=0.01)
    p.add_argument("--vf-coef", type=float, default=0.5)
    p.add_argument("--max-grad-norm", type=float, default=0.5)
    p.add_argument("--hidden", type=int, default=64)
    p.add_argument("--budget", type=int, help="student steps per environment B [domain's]")
    p.add_argument("--horizon", type=int, help="most environments H [domain's]")
    p.add_argument("--eval-episodes", type=int, help="episodes per validation θ [domain's]")
    p.add_argument("--tiny", action="store_true", help="tiny settings (tests); or UTSD_TINY=1")
    args = p.parse_args(argv)
    if args.tiny or os.environ.get("UTSD_TINY"):
        args.num_envs, args.num_steps, args.hidden, args.update_epochs = 2, 16, 16, 1
        args.budget, args.horizon, args.eval_episodes = 64, 2, 4
    return args


def layer_init(layer: nn.Linear, std: float = np.sqrt(2), bias: float = 0.0) -> nn.Linear:
    nn.init.orthogonal_(layer.weight, std)
    nn.init.constant_(layer.bias, bias)
    return layer


class Agent(nn.Module):
    def __init__(self, obs_dim: int, n_actions: int, hidden: int):
        super().__init__()
        self.critic = nn.Sequential(
            layer_init(nn.Linear(obs_dim, hidden)),
            nn.Tanh(),
            layer_init(nn.Linear(hidden, hidden)),
            nn.Tanh(),
            layer_init(nn.Linear(hidden, 1), std=1.0),
        )
        self.actor = nn.Sequential(
            layer_init(nn.Linear(obs_dim, hidden)),
            nn.Tanh(),
            layer_init(nn.Linear(hidden, hidden)),
            nn.Tanh(),
            layer_init(nn.Linear(hidden, n_actions), std=0.01),
        )

    def get_value(self, x: torch.Tensor) -> torch.Tensor:
        return self.critic(x)

    def get_action_and_value(self, x: torch.Tensor, action: torch.Tensor | None = None):
        dist = Categorical(logits=self.actor(x))
        if action is None:
            action = dist.sample()
        return action, dist.log_prob(action), dist.entropy(), self.critic(x)

    def greedy(self, obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return self.actor(torch.as_tensor(obs, dtype=torch.float32)).argmax(-1).numpy()


def train(args: argparse.Namespace, domain=None) -> dict:
    """Train one PPO student on the teacher's sequence; the sequence's summary."""
    np.random.seed(args.seed)
    torch.manual_seed(args.seed)
    mdp = {k: v for k in ("budget", "horizon", "eval_episodes") if (v := getattr(args, k))}  # utsd
    envs = TeacherVecEnv(args.teacher, domain or args.domain, n_envs=args.num_envs,  # utsd
                         seed=args.seed, mdp=mdp)  # fmt: skip
    obs_shape = envs.single_observation_space.shape
    agent = Agent(int(np.prod(obs_shape)), int(envs.single_action_space.n), args.hidden)
    optimizer = torch.optim.Adam(agent.parameters(), lr=args.learning_rate, eps=1e-5)

    n, steps = args.num_envs, args.num_steps
    batch_size = n * steps
    minibatch_size = batch_size // args.num_minibatches
    obs = torch.zeros((steps, n, *obs_shape))
    actions = torch.zeros((steps, n), dtype=torch.long)
    logprobs, rewards, dones, values = (torch.zeros((steps, n)) for _ in range(4))

    next_obs, _ = envs.reset(seed=args.seed, options={"policy": agent.greedy})  # utsd: measures π₀
    next_obs, next_done = torch.as_tensor(next_obs, dtype=torch.float32), torch.zeros(n)
    while not envs.done:  # utsd: until the student is competent, or H environments
        for step in range(steps):
            obs[step], dones[step] = next_obs, next_done
            with torch.no_grad():
                action, logprob, _, value = agent.get_action_and_value(next_obs)
            values[step], actions[step], logprobs[step] = value.flatten(), action, logprob
            next_obs, reward, terminations, truncations, _ = envs.step(action.numpy())
            rewards[step] = torch.as_tensor(reward, dtype=torch.float32)
            next_obs = torch.as_tensor(next_obs, dtype=torch.float32)
            next_done = torch.as_tensor(
                np.logical_or(terminations, truncations), dtype=torch.float32
            )

        with torch.no_grad():  # generalized advantage estimation
            next_value = agent.get_value(next_obs).reshape(1, -1)
            advantages = torch.zeros_like(rewards)
            lastgaelam = 0
            for t in reversed(range(steps)):
                nextnonterminal = 1.0 - (next_done if t == steps - 1 else dones[t + 1])
                nextvalues = next_value if t == steps - 1 else values[t + 1]
                delta = rewards[t] + args.gamma * nextvalues * nextnonterminal - values[t]
                lastgaelam = delta + args.gamma * args.gae_lambda * nextnonterminal * lastgaelam
                advantages[t] = lastgaelam
            returns = advantages + values

        b_obs = obs.reshape((-1, *obs_shape))
        b_logprobs, b_actions = logprobs.reshape(-1), actions.reshape(-1)
        b_advantages, b_returns, b_values = (x.reshape(-1) for x in (advantages, returns, values))
        for _ in range(args.update_epochs):
            order = np.random.permutation(batch_size)
            for start in range(0, batch_size, minibatch_size):
                mb = order[start : start + minibatch_size]
                _, newlogprob, entropy, newvalue = agent.get_action_and_value(
                    b_obs[mb], b_actions[mb]
                )
                ratio = (newlogprob - b_logprobs[mb]).exp()
                mb_adv = b_advantages[mb]
                mb_adv = (mb_adv - mb_adv.mean()) / (mb_adv.std() + 1e-8)
                pg_loss = torch.max(
                    -mb_adv * ratio,
                    -mb_adv * torch.clamp(ratio, 1 - args.clip_coef, 1 + args.clip_coef),
                ).mean()
                v_loss = 0.5 * ((newvalue.view(-1) - b_returns[mb]) ** 2).mean()
                loss = pg_loss - args.ent_coef * entropy.mean() + args.vf_coef * v_loss
                optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(agent.parameters(), args.max_grad_norm)
                optimizer.step()

        if envs.validation_due:  # utsd: B steps trained on θ: measure, tell the teacher, next θ
            next_obs = torch.as_tensor(envs.validate(agent.greedy), dtype=torch.float32)  # utsd
            next_done = torch.ones(n)  # utsd: new episodes

    summary = envs.summary()  # utsd: the sequence and its scores
    envs.close()
    return summary


def main(argv: list[str] | None = None) -> dict:
    args = parse_args(argv)
    summary = train(args)
    state = "competent" if summary["terminated"] else "not competent"
    print(
        f"{summary['teacher']} on {summary['domain']}: sequence {summary['sequence']}, "
        f"validation scores {[round(v, 3) for v in summary['validation_scores']]} "
        f"({state} after {summary['sequence_length']} environments)"
    )
    return summary


if __name__ == "__main__":
    main()
