#!/usr/bin/env python3
"""Times PyTorch on the same PPO work as `gait bench learn` (which embeds this file
and runs it in the same session): actor and critic MLPs (ELU), Gaussian policy with a
state-independent std, rsl_rl's loss (clipped surrogate, clipped value loss, entropy),
Adam with gradient-norm clipping; one learning iteration (epochs × mini-batches) and one
rollout inference over the environments' observations, in f32 and again under bf16
autocast (PyTorch's mixed precision: bf16 matrix products, on AMX through oneDNN where the
CPU has it) when BF16 is 1. Prints one JSON object.

    python3 tools/bench_torch.py REPEATS OBS ACTIONS HIDDEN(,-separated) SAMPLES EPOCHS MINIBATCHES ENVS THREADS [BF16]

Each learning time is the median of REPEATS iterations after one that warms up (as gait's).

BF16 is 0 where the CPU has neither AVX512-BF16 nor AMX: there oneDNN emulates bf16 products
(1.4 GFLOP/s for 51,200 x 256 x 512 on one core of an AMD EPYC Zen 2, against 58 in f32), and
one autocast iteration would take many minutes to time a path nobody would train on.
"""
import contextlib
import json
import sys
import time

import torch


def mlp(sizes):
    layers = []
    for i in range(len(sizes) - 1):
        layers.append(torch.nn.Linear(sizes[i], sizes[i + 1]))
        if i + 2 < len(sizes):
            layers.append(torch.nn.ELU())
    return torch.nn.Sequential(*layers)


def main():
    repeats = int(sys.argv[1])
    obs, act, hidden, samples, epochs, minibatches, envs, threads = sys.argv[2:10]
    bf16 = len(sys.argv) < 11 or sys.argv[10] == "1"
    obs, act, samples, epochs, minibatches, envs, threads = map(int, (obs, act, samples, epochs, minibatches, envs, threads))
    hidden = [int(h) for h in hidden.split(",")]
    torch.set_num_threads(threads)
    torch.manual_seed(0)
    actor, critic = mlp([obs] + hidden + [act]), mlp([obs] + hidden + [1])
    std = torch.nn.Parameter(torch.ones(act))
    params = list(actor.parameters()) + list(critic.parameters()) + [std]
    opt = torch.optim.Adam(params, lr=3e-4)
    x = torch.randn(samples, obs)
    a = torch.randn(samples, act)
    old_logp = torch.randn(samples)
    adv = torch.randn(samples)
    ret = torch.randn(samples)
    old_v = torch.randn(samples)
    mb = samples // minibatches

    def iteration(bf16=False):
        cast = torch.autocast("cpu", dtype=torch.bfloat16) if bf16 else contextlib.nullcontext()
        for _ in range(epochs):
            perm = torch.randperm(samples)
            for k in range(minibatches):
                idx = perm[k * mb:(k + 1) * mb]
                with cast:
                    mu = actor(x[idx])
                    v = critic(x[idx]).squeeze(-1)
                # The loss in f32, as autocast leaves it.
                mu, v = mu.float(), v.float()
                dist = torch.distributions.Normal(mu, std)
                logp = dist.log_prob(a[idx]).sum(-1)
                ratio = torch.exp(logp - old_logp[idx])
                s1 = -adv[idx] * ratio
                s2 = -adv[idx] * torch.clamp(ratio, 0.8, 1.2)
                surrogate = torch.max(s1, s2).mean()
                vc = old_v[idx] + (v - old_v[idx]).clamp(-0.2, 0.2)
                value = torch.max((v - ret[idx]) ** 2, (vc - ret[idx]) ** 2).mean()
                loss = surrogate + 0.5 * value - 0.01 * dist.entropy().sum(-1).mean()
                opt.zero_grad()
                loss.backward()
                torch.nn.utils.clip_grad_norm_(params, 1.0)
                opt.step()

    def inference():
        with torch.no_grad():
            o = torch.randn(envs, obs)
            mu = actor(o)
            _ = mu + std * torch.randn_like(mu)
            _ = critic(o)

    def timed(bf16):
        iteration(bf16)  # warm-up: the first touches every buffer (and oneDNN's kernels)
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            iteration(bf16)
            times.append(time.perf_counter() - start)
        return sorted(times)[len(times) // 2]

    learn = timed(False)
    learn_bf16 = timed(True) if bf16 else None
    inference()
    samples_inf = []
    for _ in range(10):
        start = time.perf_counter()
        inference()
        samples_inf.append(time.perf_counter() - start)
    samples_inf.sort()
    print(json.dumps({"torch_version": torch.__version__, "threads": threads,
                      "learn_iteration_s": learn, "learn_iteration_bf16_s": learn_bf16,
                      "inference_s": samples_inf[len(samples_inf) // 2]}))


if __name__ == "__main__":
    main()
