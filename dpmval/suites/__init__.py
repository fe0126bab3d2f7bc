"""The library the commands call: each validation suite or sweep of many small cases
(:mod:`.collisions`, :mod:`.ergun` with :mod:`.ergun_points`, :mod:`.oblique`,
:mod:`.pour`), the bed's velocities with resume (:mod:`.bed`), a refdem packing of the
bed (:mod:`.packing`) and any scene's case or sweep (:mod:`.cases`). Above the execution
layer and the scenes; below the commands."""
