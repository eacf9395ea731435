# yaml-language-server: $schema=../schemas/sweep.schema.json
# Learning gains on the paper case (spec 7-8): gamma in {0, 0.25, 0.5, 0.75, 1}
# times beta in {50, 500, 5000}, 15 points. gamma1/gamma2 (W and theta laws)
# move together, and so do beta1/beta2: each zip group advances its lists in
# step, and the two groups are crossed.
#
#   ailc sweep configs/sweeps/paper-gamma-beta.yaml --dry-run
#   ailc sweep configs/sweeps/paper-gamma-beta.yaml          # -> outputs/sweeps/paper-gamma-beta
#   ailc report outputs/sweeps/paper-gamma-beta
base: ../paper.yaml
zip:
  - controller.adaptation.gamma1: [0.0, 0.25, 0.5, 0.75, 1.0]
    controller.adaptation.gamma2: [0.0, 0.25, 0.5, 0.75, 1.0]
  - controller.adaptation.beta1: [50.0, 500.0, 5000.0]
    controller.adaptation.beta2: [50.0, 500.0, 5000.0]
output: ../../outputs/sweeps/paper-gamma-beta
threshold: 1.0e-5
