$schema: "https://json-schema.org/draft/2020-12/schema"
description: "configuration of the NDM bi-ventricular workflow (see docs/config.md): types and names only; the defaults live in ndm.workflow.config and the library settings classes"
type: object
properties:
  seed: {type: integer, minimum: 0}
  on_bad_input: {type: string, enum: [skip, fail], description: "rejected inputs: drop the subject or stop (default: ndm.workflow.config)"}
  device: {type: string, enum: [cpu, cuda]}
  mesh_format: {type: string, enum: [vtp, vtk, obj, stl, ply], description: "reconstructions: VTP always, plus the same meshes in this format (default: ndm.workflow.config)"}
  results: {type: string}
  cohorts_only:
    type: array
    items: {type: string}
  cohorts:
    type: object
    minProperties: 1
    additionalProperties:
      type: object
      properties:
        sheet: {type: string, description: "TSV: subject, phase, mask (type masks), gp, slices (type contours) or sax, optional lax_2ch, lax_3ch, lax_4ch (type stacks), optional split"}
        type: {type: string, enum: [masks, contours, stacks], description: "what a sheet lists (default masks: ndm.cohorts)"}
        synthetic:
          type: object
          properties:
            n: {type: integer, minimum: 1}
            population: {type: string}
            overrides: {type: object}
            split:
              type: object
              properties:
                train: {type: number, minimum: 0, maximum: 1}
                val: {type: number, minimum: 0, maximum: 1}
                test: {type: number, minimum: 0, maximum: 1}
              additionalProperties: false
          required: [n]
          additionalProperties: false
        split:
          type: object
          properties:
            train: {type: number}
            val: {type: number}
            test: {type: number}
          additionalProperties: false
        labels:
          description: "a preset name (ukbb, mnms, acdc, mmwhs, ndm: checked by ndm.cohorts) or the three numbers"
          oneOf:
            - {type: string}
            - type: object
              properties:
                lv_blood_pool: {type: integer, minimum: 1}
                lv_myocardium: {type: integer, minimum: 1}
                rv_blood_pool: {type: integer, minimum: 1}
              required: [lv_blood_pool, lv_myocardium, rv_blood_pool]
              additionalProperties: false
      oneOf:
        - required: [sheet]
        - required: [synthetic]
      if:
        properties: {type: {const: contours}}
        required: [type]
      then: {}
      else: {required: [labels]}
      additionalProperties: false
  slicing:
    type: object
    properties:
      n_sax: {type: integer, minimum: 2}
      lax_angles_deg:
        type: object
        additionalProperties: {type: number}
      n_points: {type: integer, minimum: 64}
      misalignment_mm: {type: number, minimum: 0}
      in_plane_spacing_mm: {type: ["number", "null"], exclusiveMinimum: 0}
      protocol:
        type: string
        enum: [paper, clinical]
        description: "paper: the fixed planes above; clinical: every acquisition factor drawn per subject-phase"
      acquisition:
        type: object
        description: overrides of ndm.prepare.acquisition.AcquisitionProtocol (checked by its from_dict)
    additionalProperties: false
    required: [n_sax, lax_angles_deg, n_points]
  normalisation:
    type: object
    properties:
      extent: {type: number, exclusiveMinimum: 0, maximum: 1}
      n_gt_points: {type: integer, minimum: 100}
    additionalProperties: false
  qc:
    type: object
    properties:
      render: {type: boolean}
    additionalProperties: false
  model:
    type: object
    description: overrides of ndm.model.NDMConfig (checked by NDMConfig.from_dict)
  training:
    type: object
    description: ndm.train.config.TrainingConfig (checked by TrainingConfig.from_dict)
    properties:
      stages:
        type: array
        minItems: 1
        items:
          type: object
          properties:
            name: {type: string, enum: [centre, scale, rotation, a3, offsets, a1a2, flow]}
            epochs: {type: integer, minimum: 1}
          required: [name, epochs]
          additionalProperties: false
      supervision: {type: string, enum: [dense, sparse]}
      lr: {type: number, exclusiveMinimum: 0}
      batch_size: {type: integer, minimum: 1}
      lr_schedule: {type: string, enum: [cosine, constant]}
      lr_final_scale: {type: number, exclusiveMinimum: 0, maximum: 1}
      lr_warmup_steps: {type: integer, minimum: 0}
      earlier_lr_scale: {type: number, minimum: 0}
      keep_best: {type: boolean}
      init_from: {type: [string, "null"], description: "a model.pt whose weights start the first stage"}
  models:
    type: object
    additionalProperties:
      type: object
      properties:
        cohorts:
          type: array
          minItems: 1
          items: {type: string}
        training: {type: object}
        model: {type: object}
        ablation: {type: boolean, description: "trained only by the ablation target"}
        checkpoint: {type: string, description: "a pretrained model file (instead of cohorts): not trained by the run"}
        align: {enum: [none, rigid, similarity, affine], description: "the global map its forward pass is finally aligned to the input points by (ndm.geometry.alignment; default affine)"}
      additionalProperties: false
  reconstruct:
    type: object
    properties:
      models:
        type: array
        items: {type: string}
      refined:
        type: object
        description: "methods with test-time refinement: NAME -> {model, ndm.refine.RefineSettings keys}"
        additionalProperties:
          type: object
          properties:
            model: {type: string}
            steps: {type: integer, minimum: 0}
            lr: {type: number, exclusiveMinimum: 0}
            lr_end: {type: [number, "null"], minimum: 0, description: cosine-annealed to this learning rate (null constant)}
            resolution:
              type: array
              items: {type: integer, minimum: 3}
              minItems: 2
              maxItems: 2
            flow_steps:
              type: [integer, "null"]
              minimum: 1
              description: steps of the flow's fixed-step flow_method while refining (null the model's own solver)
            flow_method: {type: string, enum: [euler, midpoint, rk4], description: the fixed-step method of flow_steps}
            coverage: {type: number, minimum: 0}
            anchor: {type: number, minimum: 0}
            roughness: {type: number, minimum: 0, description: weight of the parameter functions' curvature along u (L_r)}
            slice_shifts: {type: boolean, description: also estimate one in-plane shift per slice}
            shift_weight: {type: number, minimum: 0}
            field_steps: {type: integer, minimum: 0, description: Adam steps of the per-subject kernel-flow registration (0 off)}
            field_lr: {type: number, exclusiveMinimum: 0}
            field_width: {type: number, exclusiveMinimum: 0, description: Gaussian width of the kernel flow (normalised units)}
            field_centres: {type: integer, minimum: 1, description: kernel centres per surface}
            field_smoothness: {type: number, minimum: 0, description: weight of the flow's squared RKHS norm}
            section: {type: number, minimum: 0, description: "weight of the distance from each surface's outline in a closed contour's slice plane to that contour (ndm.geometry.sections)"}
            passes: {type: integer, minimum: 1, description: "forward passes on seeded draws of the encoder's input, averaged (> 1 only with steps and field_steps 0)"}
            align: {enum: [none, rigid, similarity, affine], description: "the global map the result is finally aligned to the input points by (default affine)"}
          required: [model]
          additionalProperties: false
    additionalProperties: false
  fidelity:
    type: object
    description: data-fidelity tables of contour cohorts (no ground truth)
    properties:
      methods:
        type: array
        items: {type: string}
    additionalProperties: false
  baselines:
    type: object
    properties:
      template_model: {type: string}
      fit:
        type: object
        properties:
          steps_per_stage: {type: integer, minimum: 1}
          lr: {type: number, exclusiveMinimum: 0}
          smoothness: {type: number, minimum: 0}
          resolution:
            type: array
            items: {type: integer, minimum: 2}
            minItems: 2
            maxItems: 2
        additionalProperties: false
      mrnet:
        type: object
        description: ndm.baselines.mrnet.MRNetSettings (checked by its from_dict)
    additionalProperties: false
  evaluate:
    type: object
    properties:
      cohorts:
        type: array
        items: {type: string}
      methods:
        type: array
        items: {type: string}
      split: {type: string, enum: [train, val, test, all]}
      n_points: {type: integer, minimum: 100}
      seed: {type: integer, minimum: 0}
      residual: {type: boolean}
      figure_subjects:
        oneOf:
          - {type: integer, minimum: 0}
          - {type: array, items: {type: string}}
    additionalProperties: false
  robustness:
    type: object
    description: "the robustness target: the test split re-sliced at one acquisition factor's levels at a time"
    properties:
      cohorts:
        type: array
        items: {type: string}
      methods:
        type: array
        items: {type: string}
    additionalProperties: false
  ablation:
    type: object
    properties:
      models:
        type: array
        items: {type: string}
    additionalProperties: false
  atlas:
    type: object
    properties:
      model: {type: string}
      split: {type: string, enum: [train, val, test, all]}
      models:
        type: object
        description: cohort -> its atlas method (a model or a reconstruct.refined entry), instead of atlas.model
        additionalProperties: {type: string}
      groups:
        type: object
        description: cohort -> the clinical group (truth `group`) that stands for it in the all-cohorts atlas
        additionalProperties: {type: string}
      reference:
        type: string
        description: the cohort the all-cohorts summary compares every other cohort with (default the first)
    additionalProperties: false
  cycle:
    type: object
    description: whole cycles of contour series (target cycle)
    properties:
      method: {type: string}
      sheets:
        type: object
        description: contour cohort -> its cycle sheet (TSV subject, frame, gp, slices)
        additionalProperties: {type: string}
    additionalProperties: false
additionalProperties: false
required: [seed, cohorts, slicing]
