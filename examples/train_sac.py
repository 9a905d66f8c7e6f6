"""Train a SAC agent on an avoidance task from IPE observations only, through the native vector env.

    python examples/train_sac.py --task ground --out runs/agents/sac_ground

The same observations, options and files as ``examples/train_ppo.py``. The benchmark loads the
folder as ``sac`` (``--agents runs/agents``) or ``sac=runs/agents/sac_ground``, from agent.json and
agent.pt only.

Budget (``ipe_gym.avoidance.rl.BUDGETS``): 100k steps on 8 vehicles, one gradient step of batch 256
per vector step, 64-64 MLP.
"""

from ipe_gym.avoidance.rl import main

if __name__ == "__main__":
    main("sac")
