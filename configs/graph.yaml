# The default node graph for `phyre-ros launch`: node name -> kind and ROS parameters.
# Command-line options override: --fwd sets fwd.model/checkpoint, --classifier classifier.*.
# A node may set `threads:` (compute threads of its process; default 1, see phyre_ros/launch.py).
sim:
  kind: sim
  params:
    workers: 1          # 1: in the node's process (0: a pool of all cores). On 2 cores the
                        # pool's copies cost more than it gains (bench/rank_speed.py)
fwd:
  kind: fwd
  params:
    model: oracle
    checkpoint: ""
    tau: 0              # context frames the model needs (0: any)
    tau_prime: 20       # longest horizon served
classifier:
  kind: classifier
  params:
    classifier: touch
    checkpoint: ""
search:
  kind: search
  params:
    simulator: sim
    forward_model: fwd
    classifier: classifier
    batch: 100          # actions per service call (search_node.search.SearchConfig.batch)
    gt_samples: 4
    service_timeout: 300.0  # s per batched call; learned models on 2 CPU cores can take a while
