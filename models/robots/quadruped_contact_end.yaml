# The shipped quadruped (quadruped.yaml) whose episodes also end when its torso touches the
# ground (legged_gym's terminate_after_contacts_on): beside the paper's fall rule, which a
# torso resting on its front end never meets (docs/evaluation.md: the RL quadruped's crawl).
extends: quadruped
name: quadruped_contact_end
terminate_on_contact: [torso]
