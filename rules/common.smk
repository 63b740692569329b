# The plan of the whole run (ndm.workflow): typed config, cohorts, and every rule's inputs, outputs and
# parameters. A sheet cohort's subjects after input QC are read from its QC table, i.e. after the `input_qc`
# checkpoint (rules/prepare.smk) has run; nothing is read from or written to the results while parsing.
from ndm.anatomy import PHASES, SURFACES
from ndm.workflow import WorkflowPlan
from ndm.workflow.cohort_set import name_pattern

PLAN = WorkflowPlan.from_config(config, qc_table=lambda cohort: checkpoints.input_qc.get(cohort=cohort).output.table)
P, LOG, BENCHMARK = PLAN.layout.path, PLAN.layout.log, PLAN.layout.benchmark
SHEET_SCHEMAS = {"masks": "../workflow/schemas/sheet.schema.yaml",
                 "contours": "../workflow/schemas/contour_sheet.schema.yaml",
                 "stacks": "../workflow/schemas/stack_sheet.schema.yaml"}
for _cohort in PLAN.cohorts.configured.values():
    if _cohort.kind in SHEET_SCHEMAS:
        validate(_cohort.table, SHEET_SCHEMAS[_cohort.kind])


def evaluation_table(name, caption):
    """Output ``results/{cohort}/tables/NAME``, shown in the report under Evaluation (per cohort)."""
    return report(P("table", name=name), caption=f"../workflow/report/{caption}.rst", category="Evaluation",
                  subcategory="{cohort}")


wildcard_constraints:
    cohort="[A-Za-z0-9_-]+",
    subject="[A-Za-z0-9._-]+",
    phase="ED|ES",
