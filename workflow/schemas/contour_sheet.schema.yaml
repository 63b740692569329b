$schema: "https://json-schema.org/draft/2020-12/schema"
description: a contour cohort sheet (type contours), one row per subject and phase
type: object
properties:
  subject: {type: string, pattern: "^[A-Za-z0-9._-]+$"}
  phase: {type: string, enum: [ED, ES]}
  gp: {type: string, description: biv-me guide-point file (GPFile_NNN.txt), relative to the sheet or absolute}
  slices: {type: string, description: its SliceInfoFile.txt}
  split: {type: string, enum: [train, val, test]}
  peer_lv_endo: {type: string, description: the peer tool's fitted LV endocardium for the same frame (optional)}
  peer_lv_epi: {type: string, description: the peer tool's fitted epicardium (optional)}
  peer_rv: {type: string, description: the peer tool's fitted RV endocardium (optional)}
required: [subject, phase, gp, slices]
