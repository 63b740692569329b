# A candidate step 3 of the pretrained model's recipe, measured and NOT shipped (docs/architecture.md, "Normal
# consistency in the flow stage": its refinement of bivme-patient1 ES misses 1.05 mm on 1 thread): the shipped file
# (config/full_flow_2.yaml's result) trained 6 more flow epochs at lr 5e-4 with the normal-consistency term L_n at
# weight 0.1 (training.weights.normal), the epoch of lowest validation CD kept. Merged over the other two:
#   cp models/ndm_pretrained.pt results_full/ndm_flow_step2.pt
#   snakemake --cores 2 --configfile config/full.yaml config/full_flow.yaml config/full_flow_2.yaml \
#     config/full_flow_3.yaml -- results_full/models/ndm/model.pt
# (the measured file was trained by the same train_stage call on 2 threads; the rule trains on 1, which rounds
# differently)
training:
  init_from: results_full/ndm_flow_step2.pt
  weights: {chamfer: 1.0, displacement: 0.1, smoothness: 0.05, roughness: 1.0e-6, normal: 0.1}
  stages:
    - {name: flow, epochs: 6}
