# The final target: preparation, trained models and every reconstruction of every configured cohort.


rule atlas:
    input:
        rules.prepare.input,
        [f"{R}/models/{m}/model.pt" for m in MODELS],
        [f for c in COHORTS for f in reconstruction_outputs(c)],
