use ddmr::*;
fn main() {
    for inner in [
        InnerController::Asmc,
        InnerController::Smc,
        InnerController::Pid,
    ] {
        for gs in [GainSource::Fixed, GainSource::NnTuner] {
            for t in [15.0, 20.0] {
                let cfg = SimConfig {
                    inner_controller: inner,
                    gain_source: gs,
                    episode_seconds: t,
                    ..SimConfig::default()
                };
                let mut sim = Sim::new(cfg).unwrap();
                sim.reset(0, &ScenarioSource::Fixed(Scenario::paper()), None)
                    .unwrap();
                let m = sim.run_episode(&[0.0; 3]).unwrap();
                println!(
                    "{:?} {:?} T={} x={:.4} y={:.4} max={:.3} div={} K={:?}",
                    inner,
                    gs,
                    t,
                    m.rmse_x,
                    m.rmse_y,
                    m.max_position_error,
                    m.diverged,
                    sim.gains()
                );
            }
        }
    }
}
