# The LeRobot plugins of policies/ (policy types and the `torcs` env), installed editable into the
# venv so that stock lerobot-train and lerobot-eval discover them. Included by the top-level Makefile.
POLICY_PLUGINS := policies/lerobot_policy_torcs
POLICIES_STAMP := $(VENV)/.policies-installed

.PHONY: policies
policies: $(POLICIES_STAMP)

$(POLICIES_STAMP): $(STAMP) $(foreach p,$(POLICY_PLUGINS),$(p)/pyproject.toml)
	@echo ">> installing the LeRobot plugins: $(POLICY_PLUGINS)"
	$(PY) -m pip install -q --no-deps $(foreach p,$(POLICY_PLUGINS),-e $(p))
	@touch $@

EXTRA_SETUP += policies
