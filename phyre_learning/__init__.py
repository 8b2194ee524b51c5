"""What training any learned model needs: the shared training data (``dataset.py``), the train loop
and validation (``training.py``), checkpoints (``checkpoints.py``), devices, the frame encoder and the
frame helpers. It knows no model by name: the registry (``phyre_models``) hands it a learner."""
