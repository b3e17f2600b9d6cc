// The mothers' colours. The palette is the plots' (gcs.plots.mother_colour), sent in the config. A mother the
// service is configured with (RECOVERY_MOTHER_SYSTEM_IDS) keeps the colour of her place in that list, whichever
// plan is shown, so that her marker, her route, her UAVs' paths and her rows keep one colour across replans
// (a live plan may leave a stale mother out). A plan's mother the service is not configured with (an explicit
// scenario's) takes the next colour no configured mother has, in the plan's order.

export class MotherPalette {
  constructor(config) {
    this.colours = config.mother_colours;
    this.configured = config.mother_system_ids ?? [config.mother_system_id];
    this.several = this.configured.length > 1; // one mother: the console draws her as it always has
  }

  isConfigured(systemId) {
    return this.configured.includes(systemId);
  }

  configuredColour(systemId) {
    const index = this.configured.indexOf(systemId);
    return index < 0 ? null : this.colours[index % this.colours.length];
  }

  // A plan for several mothers: system id -> colour, for each of its mothers. A plan for one: an empty map.
  planColours(plan) {
    const colours = new Map();
    if (!plan.mothers) return colours;
    let spare = this.configured.length;
    for (const mother of plan.mothers) {
      const index = this.configured.indexOf(mother.system_id);
      colours.set(mother.system_id, this.colours[(index < 0 ? spare++ : index) % this.colours.length]);
    }
    return colours;
  }
}
