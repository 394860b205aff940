use policy::{Expert, Policy, PolicyFile};
use trainer::Flight;
use vehicle_sim::{SimConfig, targets};
fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let PolicyFile::Expert(f) = policy::load_file(std::path::Path::new(&args[1]))? else {
        anyhow::bail!("not expert")
    };
    let mut expert = Expert::new(f.model, f.world, f.planner)?;
    let set = targets::parse_csv(&std::fs::read_to_string(&args[2])?)?;
    let mode: u32 = args[3].parse()?;
    let sim = SimConfig::default();
    let mut flight = Flight::new(&sim, &set, 0).with_look_ahead(8);
    expert.reset();
    let mut off = 0u32;
    let mut last_target = None;
    for _ in 0..12000 {
        let step = flight.step(|o| {
            if mode == 1 && last_target.is_some() && last_target != Some(o.target) {
                expert.decide_now(o);
            }
            last_target = Some(o.target);
            expert.act(o)
        });
        off += u32::from(!step.in_bounds);
    }
    println!("{} {:.2}", flight.hits(), off as f64 * 0.01);
    Ok(())
}
