# cf134, the paper's 134 g quadrotor (assets/vehicles/cf134.xml, cf134.md). Its parameters are the
# shared defaults of base.yaml, where each has its unit and source; it flies the `physical` preset
# of cf134.realism.yaml unless a config says `realism: ideal`.
realism: physical
