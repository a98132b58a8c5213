//! the process-wide kernel choice (`kernels::active`, `kernels::force`, `DRILLOPT_KERNEL`):
//! one test alone in its process, since it sets the environment.

use drill_core::kernels::{self, Choice, Kernel, ENV};
use drill_core::DrillError;

#[test]
fn the_choice_follows_the_environment_until_forced() {
    std::env::set_var(ENV, "portable");
    assert_eq!(kernels::active().unwrap(), Kernel::Portable);
    std::env::set_var(ENV, "fastest");
    match kernels::active() {
        Err(DrillError::InvalidParameter { field, .. }) => assert_eq!(field, ENV),
        other => panic!("{other:?}"),
    }
    std::env::set_var(ENV, "auto");
    assert_eq!(kernels::active().unwrap(), Kernel::detect());
    std::env::remove_var(ENV);
    assert_eq!(kernels::active().unwrap(), Kernel::detect());
    kernels::force(Choice::Portable).unwrap();
    std::env::set_var(ENV, "auto");
    assert_eq!(kernels::active().unwrap(), Kernel::Portable);
    kernels::force(Choice::Auto).unwrap();
    std::env::set_var(ENV, "portable");
    assert_eq!(kernels::active().unwrap(), Kernel::detect());
    std::env::remove_var(ENV);
}
