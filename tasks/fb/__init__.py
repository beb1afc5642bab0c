"""Forward-backward (FB) tasks: reward-free envs for FB agents, and the reward prompts they are asked.

`prompts` holds the prompt reward functions (array code for torch and numpy alike) and
`split_features`; `fb_task.FBTask` is the env, with its `backward` observation group and
`prompt_reward(name)`.
"""
