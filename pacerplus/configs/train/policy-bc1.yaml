# The shipped first policy (models/policy/policy.onnx, MODEL_CARD.md): behaviour cloning on the default
# collect config's first 20 items (s0-000000..s0-000019), a 3 x 256 MLP for 40 epochs. Reproduce:
#   pacerplus train collect --out DATA --items 20 && pacerplus train fit --config pacerplus/configs/train/policy-bc1.yaml --data DATA --out MODEL_DIR
#   pacerplus train export --model MODEL_DIR --out pacerplus/models/policy/policy.onnx
fit:
  hidden: [256, 256, 256]      # 3 x 512 (the default) did no better on the benchmark (24 falls on the eight 10 s cases either way) at ~3x the network's CPU time
  epochs: 40
