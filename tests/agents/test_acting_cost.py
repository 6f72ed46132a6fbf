"""An agent that only acts builds no optimizer, so a worker process never imports torch._dynamo (about 3 s)."""

import json
import os
import subprocess
import sys

CHILD = """
import json, sys
from urbanexp.agents import AGENTS, AgentSpec, build_agent
from urbanexp.agents.base import stack_observations
from urbanexp.envs import make_env
env = make_env("town-grid")
obs, info = env.reset(seed=0)
for name in AGENTS.names():
    params = {"width": 8, "blocks": [1, 1]} if name == "resnet-sl" else {}
    agent = build_agent(AgentSpec(name, params), env.observation_space, env.action_space, seed=0)
    agent.set_weights(agent.get_weights())  # what a rollout worker does before each rollout
    agent.on_episode_start(0, info)
    agent.act(stack_observations([obs]), deterministic=False)
after_acting = "torch._dynamo" in sys.modules
build_agent(AgentSpec("ppo-gnn"), env.observation_space, env.action_space, seed=0).optimizer  # what learning asks for
print(json.dumps({"after_acting": after_acting, "after_optimizer": "torch._dynamo" in sys.modules}))
"""


def test_building_and_acting_with_every_agent_imports_no_optimizer_machinery():
    env = {**os.environ, "SDL_VIDEODRIVER": "offscreen"}
    out = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result == {"after_acting": False, "after_optimizer": True}  # the second: the check can see the import
