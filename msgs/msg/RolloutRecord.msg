# One scored rollout, as recorded in rollouts.mcap.
string task_id
float32[3] action
string model              # the forward model that served it
string model_version
string classifier
uint32 tau                # context frames
uint32 tau_prime          # predicted seconds
Frames context            # tau x H x W
Frames predicted          # tau_prime x H x W
float32[] latents
uint32[] latent_shape
float32 score
int8 gt_status            # 1 SOLVED, -1 NOT_SOLVED (from the action cache)
Frames gt_frames          # tau_prime x H x W ground truth for sampled rollouts, else count 0
float32 simulate_ms       # per-rollout share of each batched call
float32 rollout_ms
float32 score_ms
string simulator_node     # the nodes that served its batch (several replicas may share a run)
string forward_model_node
string classifier_node
