# The final target. Until training and the atlas stages land, it is every preparation output.


rule atlas:
    input:
        rules.prepare.input,
