"""Train a PPO agent on an avoidance task from IPE observations only, through the native vector env.

    python examples/train_ppo.py --task ground --out runs/agents/ppo_ground

Observations: motor commands, side pairs, IMU, attitude error, and the task's goal vector, velocity
and attitude estimates (``ipe_gym.avoidance.encoding.ObservationEncoder``); ``--information BASELINE``
adds the Shannon information of each motor command; ``--oracle`` trains the reference agent that
also sees the true distances. ``--residual pf-temporal --models runs/models40`` trains a correction
to the temporal field's action instead: the agent also sees that field's action and sensed surfaces,
and each vehicle flies the field's action plus half the agent's (``ipe_gym.avoidance.residual``).
Writes agent.zip (SB3's archive), agent.pt (weights), agent.json
(plain settings) and learning_curve.csv/.png; the benchmark loads the folder as ``ppo`` (``--agents
runs/agents``) or ``ppo=runs/agents/ppo_ground``, reading only agent.json and agent.pt, so it runs no
code from the folder (``ipe_gym.avoidance.agents.AgentPolicy``). ``--tensorboard DIR`` also logs
the training to TensorBoard through SB3's own logger, into ``DIR/<out's name>_<n>/``.

Budget (``ipe_gym.avoidance.rl.BUDGETS``): 300k steps on 16 vehicles, 256 steps per rollout,
64-64 MLP; about 3 minutes on a 2-core machine.
"""

from ipe_gym.avoidance.rl import main

if __name__ == "__main__":
    main("ppo")
