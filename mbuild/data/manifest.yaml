# External inputs of mbuild, as paths under the data root (../shared/data by default,
# --data or $MBUILD_DATA to override) with their sha256. See ../shared/data/README.md.
files:
  charles-hindlimb/charles_hindlimb.osim:
    sha256: 9329805a7b241f5246128270de9c970bb4bafe961fbbfa657426ec2737643a12
  charles-hindlimb/charles_hindlimb.yaml:
    sha256: 67011ada2b7e1f2cd5bb76d5129857969454b65a09ada5ee4709658e8a4b64c4
  charles-hindlimb/points/Pelvis_r.xyz:
    sha256: ab9e24a48a5d491c21abc9be338a2bc67a2ea3655f9889cf297d8a009594b631
    units: cm
  charles-hindlimb/points/femur_r.xyz:
    sha256: e05daaeaabe3695a6778b4fff9a1d6bba77f50d4eb33b1c9a08b8a01dd527a63
    units: cm
  charles-hindlimb/points/foot_r.xyz:
    sha256: f518ef15e83b66ba0b3876f7df7d30baf4c802ce4da901ff7d2b3c3fd61617df
    units: cm
  charles-hindlimb/points/tibfib_r.xyz:
    sha256: 59deddb73bb2b05b8d4fab483911433c2aaa5ff73cefb9be19c847ee2b6833ca
    units: cm
  farms-mouse/meshes/stl/Cervical1.stl:
    sha256: 35bfe45d2dd18bc4dad3fee0783f952423caea846c69a3bef3396aaa750c2d7c
    units: m
  farms-mouse/meshes/stl/Cervical2.stl:
    sha256: c0ceef54af66cce213d787eedb5483a3fbc2980d8f548eff59d19a4005d8cee3
    units: m
  farms-mouse/meshes/stl/Cervical3.stl:
    sha256: 75503c1cd6529fc93430eb918079a2a2c76d88de64cc37bfff959b539b52d800
    units: m
  farms-mouse/meshes/stl/Cervical4.stl:
    sha256: 124a7354f0a5c3a11cf4404f9556906141a2450c30e9879f550b54a0a28eee6e
    units: m
  farms-mouse/meshes/stl/Cervical5.stl:
    sha256: 5b5acadef1cce05f554dff88e17e1516f7c481b545b030428e45176241eaddfe
    units: m
  farms-mouse/meshes/stl/Cervical6.stl:
    sha256: 27cbee00c450a7fde7461852590059e8ca1cb904de9ec90799dd629ca57f4d86
    units: m
  farms-mouse/meshes/stl/Cervical7.stl:
    sha256: f2498b730bd40d83614fa0208b68533098f78e1ed09098c6fd9696e62c004219
    units: m
  farms-mouse/meshes/stl/Cervical8.stl:
    sha256: 15d1678338a21f7d028c63e30244808767f8afd403ec130c021b7760cde18907
    units: m
  farms-mouse/meshes/stl/Head.stl:
    sha256: c6d60831f52ba9ea2dde27119e0f13ca62ad8fc1eb46b9664c564f99d9d984c0
    units: m
  farms-mouse/meshes/stl/LBPhalange1.stl:
    sha256: 301b9bb9b4592b7ecc776371ce41e8ff27c26509799369a031301931182747dd
    units: m
  farms-mouse/meshes/stl/LBPhalange2.stl:
    sha256: 1938ba2539a36e7e5bb72544f10e0d8e6763c15cdc90f5261876189a8f1747d8
    units: m
  farms-mouse/meshes/stl/LBPhalange3.stl:
    sha256: 6455b91d1a997bb47c74d2d7a6ede2d0b9cad560f66002f82622d0a4b67b5f84
    units: m
  farms-mouse/meshes/stl/LBPhalange4.stl:
    sha256: 18f705f69befc6090673f1bd83e9a95c7944f61df4d1c96047e895dfdccbb014
    units: m
  farms-mouse/meshes/stl/LBPhalange5.stl:
    sha256: 692075fce21bdea67de493351aa8199e1e2ae6a563cc69557a358a396fb68751
    units: m
  farms-mouse/meshes/stl/LCarpus.stl:
    sha256: 98c9c8fb27abf48d012f0ea490618973b91978db2972111cedd8d916e49ad94c
    units: m
  farms-mouse/meshes/stl/LFPhalange1.stl:
    sha256: ffce1bcbc98473dfcd30207e426ad85c7c9f3ba43f9d92a952cb103537a20b72
    units: m
  farms-mouse/meshes/stl/LFPhalange2.stl:
    sha256: 391920a8a3ca77baa4f0c5a06720469a5a2b3c2f748878bdc757d507191a5c43
    units: m
  farms-mouse/meshes/stl/LFPhalange3.stl:
    sha256: a5f517f141440108e8b3cdd8279f8e7c7fe0ac577a9cad307faf1fd51d27f9dd
    units: m
  farms-mouse/meshes/stl/LFPhalange4.stl:
    sha256: 4841078a7aacbd14db0569c1f0f1181f3793c7afbf0c366f39d82ca5a7144368
    units: m
  farms-mouse/meshes/stl/LFPhalange5.stl:
    sha256: 7e2fbab4766b2f5a282045064c2550273c0fa8f8250f32c386ecb7d75a0a4bbb
    units: m
  farms-mouse/meshes/stl/LFemur.stl:
    sha256: 9ef792c6b87ed576eb20fb8a198e18c8aada5b1d7056023d394d53b747ca7233
    units: m
  farms-mouse/meshes/stl/LHumerus.stl:
    sha256: 6ba9f98841fdf8b602dad7ead3a8b9bbf76d8ced0147744a76f5babdaed8d573
    units: m
  farms-mouse/meshes/stl/LMetaCarpus1.stl:
    sha256: c9307af979d6c80035f6e67b7d962b56be00965fe773f942e668dd61bb8ded87
    units: m
  farms-mouse/meshes/stl/LMetaCarpus2.stl:
    sha256: e93b7fb151882e05aa71035cc4f5614453f3a602616e660eebbebe2e40cd4562
    units: m
  farms-mouse/meshes/stl/LMetaCarpus3.stl:
    sha256: b1d7c4a072aa40c83f2887eb858511d94e037dde9598be126e04b7d54ad18718
    units: m
  farms-mouse/meshes/stl/LMetaCarpus4.stl:
    sha256: 8576721a6c390825f77426bc5fa358cb7c41bac52d7d8da644dfb8924ed3798b
    units: m
  farms-mouse/meshes/stl/LMetaCarpus5.stl:
    sha256: 0ff9d2e72137320030adfbc9144eb8e860112e15622628c209de79dc22b58471
    units: m
  farms-mouse/meshes/stl/LMetatarsus1.stl:
    sha256: 9db899a8598fae6566c3e81f06b4fe1af947dde9f82ff031106d8042673482f8
    units: m
  farms-mouse/meshes/stl/LMetatarsus2.stl:
    sha256: 8604f96640563469706467337274720908befb3db9731bf99ac9d7f8944ea3cf
    units: m
  farms-mouse/meshes/stl/LMetatarsus3.stl:
    sha256: 2e91dc10b970cb2e23cf2417ff5a5a25aa3d3584a171d6edf30e84d568fcd63e
    units: m
  farms-mouse/meshes/stl/LMetatarsus4.stl:
    sha256: 0092ad557032183c721f39732a8a4e7bea36bce0ca51e25ae4181d2a8d550dfa
    units: m
  farms-mouse/meshes/stl/LMetatarsus5.stl:
    sha256: ae6bdbd13ca35dcd76f32efc57c5253a0398dfcbbd6fd84222acb14bde30fbd7
    units: m
  farms-mouse/meshes/stl/LRadius.stl:
    sha256: 23f71d0028674fd4c0047993370d3cf3500f04d90553a9040466dc95e4d4a846
    units: m
  farms-mouse/meshes/stl/LScapula.stl:
    sha256: e96349cffe773073dfada9473cae2cc73a1f18a15e5dbb95c418af70cbf86e43
    units: m
  farms-mouse/meshes/stl/LTarsus.stl:
    sha256: 06cdcbb2c738171b0575ab20fc1b1f2bf0350ebd99f5a45ba7fe0b74c24a08ad
    units: m
  farms-mouse/meshes/stl/LTibia.stl:
    sha256: 775483b08f3b91df8d67ef43484abe46198929adc753a3d752cb910b414ab278
    units: m
  farms-mouse/meshes/stl/LUlna.stl:
    sha256: 2d6b4d2d8222f4a6473a71ecb2d57581b820ac645b84557b61daf62c51dee841
    units: m
  farms-mouse/meshes/stl/Lumbar1.stl:
    sha256: d71f5abd83fbe54a827dcf60a30f013a091f2391ac09baad436bfc671612bc8a
    units: m
  farms-mouse/meshes/stl/Lumbar2.stl:
    sha256: ef713583c112bf50695525405b53d6c469d40d90b29334c8c91ae7e29cf498d1
    units: m
  farms-mouse/meshes/stl/Lumbar3.stl:
    sha256: 9d497406c49344c4b91541772f8344828087b4fc0015c133f7f460eae129bdce
    units: m
  farms-mouse/meshes/stl/Lumbar4.stl:
    sha256: ba79e5db01bf0104bdee897164895e1e4509e77aea87c7600dca2dd2c524f591
    units: m
  farms-mouse/meshes/stl/Lumbar5.stl:
    sha256: bba3c1537d1923d5b094f1b8f3909253acc84224e30f2f779d9fc1fc88a54121
    units: m
  farms-mouse/meshes/stl/Lumbar6.stl:
    sha256: e65677fd862969d5a5601f26403d50ce38e273519e00b81c0f85d9d5197dffc4
    units: m
  farms-mouse/meshes/stl/Pelvis.stl:
    sha256: 45a5cd8ef59883aa274d06249dc2b6153e3d0077d2c69efaa4659d2603e029da
    units: m
  farms-mouse/meshes/stl/RBPhalange1.stl:
    sha256: 1f76a2d034efbcdf19c17c59b7576305a3fa4b6d7e3a3705023d1e5446d9f15a
    units: m
  farms-mouse/meshes/stl/RBPhalange2.stl:
    sha256: 9bc84d105b01b54298a7c1aba02fd7cc3ffb7ef73d3a23e07e8d5c157000b546
    units: m
  farms-mouse/meshes/stl/RBPhalange3.stl:
    sha256: f694787bad154bf8ce3ab67beb8530a3253919cedf1da2e9b89e5f7a164df270
    units: m
  farms-mouse/meshes/stl/RBPhalange4.stl:
    sha256: 8df5514b0f252570eb9563b5c3a65c8848a560a4ca4c326826ce325a01958199
    units: m
  farms-mouse/meshes/stl/RBPhalange5.stl:
    sha256: a8aacfa3f04187ce03b764ca8299a70534914d04049b82647290d685ce244901
    units: m
  farms-mouse/meshes/stl/RCarpus.stl:
    sha256: c49665dad709c98a0c388756a4ba4cdf6c62fa99e048a401256e246e37865896
    units: m
  farms-mouse/meshes/stl/RFPhalange1.stl:
    sha256: bc435a40e42f83934558c4b36c417af5970aaed505061af61e3e48a9b089da6f
    units: m
  farms-mouse/meshes/stl/RFPhalange2.stl:
    sha256: ec736470d8d8ebf12036e7a73f8209679de9c964999bb77ea768d8358f196cc2
    units: m
  farms-mouse/meshes/stl/RFPhalange3.stl:
    sha256: 84b1e135a37685bd12e3916665c75b0a44084c9ba0a6a33b49e01622ec0155c5
    units: m
  farms-mouse/meshes/stl/RFPhalange4.stl:
    sha256: b5ef04d9ebead13e8d8ea005ad038bb6961ccd7b5a5858cb59d7aaa05347824a
    units: m
  farms-mouse/meshes/stl/RFPhalange5.stl:
    sha256: e2fb2c9d4fb400844e48e126b99e7e21dc7eab24570a7f61ecd3aa75df90c5e7
    units: m
  farms-mouse/meshes/stl/RFemur.stl:
    sha256: 5c04ce0d6a2e2c673e237d86bb969e56c073549ae6e7ea62e04c7cea5a0d6ba8
    units: m
  farms-mouse/meshes/stl/RHumerus.stl:
    sha256: b3454244c77c13aa29a3a4ef27118370141c184ecf3dbb23460af3611c25fe99
    units: m
  farms-mouse/meshes/stl/RMetaCarpus1.stl:
    sha256: 12ffaf51aad04e274e84e267ba357c13acc8c2f75482f1e7f109f0db16f0128d
    units: m
  farms-mouse/meshes/stl/RMetaCarpus2.stl:
    sha256: 3e669ff8bd269fd6f328e732cc410652335c47caa7f89604d82abcf137a61010
    units: m
  farms-mouse/meshes/stl/RMetaCarpus3.stl:
    sha256: 1b63006fe2a8fa317b29ae0125bfe057ab73d140400f5bef5cc47af1877536e2
    units: m
  farms-mouse/meshes/stl/RMetaCarpus4.stl:
    sha256: c0ea03a09ecfc63741cafee6c0de8d0c9f9572556522addc804ef01540819fb7
    units: m
  farms-mouse/meshes/stl/RMetaCarpus5.stl:
    sha256: 099a952182862e3ed09823863c2fa01ac8a236a806f1374f4627136a547a750e
    units: m
  farms-mouse/meshes/stl/RMetatarsus1.stl:
    sha256: 43b49ba43138f5cb8cc0df74a4f3393adadf4fb37f9ba6be5f25aaf327f0b82d
    units: m
  farms-mouse/meshes/stl/RMetatarsus2.stl:
    sha256: 4507abc773e426cb3b85b53ff8cdd183c4d009e0adf38ed6a18029ff6d15000e
    units: m
  farms-mouse/meshes/stl/RMetatarsus3.stl:
    sha256: 0cc266f398d840acd2acaed97c2f667c0d8eb0ca2cbe0c631a621b7a315226ec
    units: m
  farms-mouse/meshes/stl/RMetatarsus4.stl:
    sha256: 765edb1fc6fed46d571e11403ae6c1a610101b90c7b7333d1beb3c6169f5792b
    units: m
  farms-mouse/meshes/stl/RMetatarsus5.stl:
    sha256: 52bd033d383ed6fea2d161fad4344040860dfa9fe0d51b95143c83ff58c05ada
    units: m
  farms-mouse/meshes/stl/RRadius.stl:
    sha256: d5a7e162b2dd715d94cb7ac6ab3fc9acfa2075376a63fc781d2849b73d213023
    units: m
  farms-mouse/meshes/stl/RScapula.stl:
    sha256: 93183eb2e5385e928cb05836a999b043747919eab070cfe1ba919191270fe632
    units: m
  farms-mouse/meshes/stl/RTarsus.stl:
    sha256: 413587ab9b1973d05b944dae3e49d68ce8441ffc5f94219cf5f1cee16decb72f
    units: m
  farms-mouse/meshes/stl/RTibia.stl:
    sha256: 756104efa5326d0a1e944a5070e86639d99cd53f797fdbb933a8b2e9a6ac0c24
    units: m
  farms-mouse/meshes/stl/RUlna.stl:
    sha256: 313cd354f2d8cef56e054c856eb3a2516b77369dbee2e0a0edcb5c70d68cdf56
    units: m
  farms-mouse/meshes/stl/Tail1.stl:
    sha256: 82d79caa28a11847203ade24310c920047cba40e6724a84a65b3e07c6542fc28
    units: m
  farms-mouse/meshes/stl/Tail10.stl:
    sha256: a9939e61fd564a7810cac5c9e8003028e5bbe6b6edc2098a99ffd87d08b2170a
    units: m
  farms-mouse/meshes/stl/Tail11.stl:
    sha256: e93f240b614d2e53a86922ff32238b14f928bd0411a3726635823a558a55cb5b
    units: m
  farms-mouse/meshes/stl/Tail12.stl:
    sha256: fb02e8fdc769cd1dacffa8eb307ceee61d12ba6f748c1e47fd4d4f3e5d5b3a08
    units: m
  farms-mouse/meshes/stl/Tail13.stl:
    sha256: 1b9415c10be44608b595fac118dc06179f130feac80e27a3e16241870a1047f1
    units: m
  farms-mouse/meshes/stl/Tail14.stl:
    sha256: 99e2d504aef91ec3911aa795012a332c40544f7f71eeb270c5cb9b866ab12a43
    units: m
  farms-mouse/meshes/stl/Tail15.stl:
    sha256: 72f595942aa98c5c4596025e90b1dc107f92f286e487b87aa94b52c73c37ba32
    units: m
  farms-mouse/meshes/stl/Tail16.stl:
    sha256: 87ca05fa8715be362b63e3934886354cdd4aba9ddd172cb4f90850858382298c
    units: m
  farms-mouse/meshes/stl/Tail17.stl:
    sha256: 6ea7123ec4e899d4c8bfc4a0c05afa523f9669659602bb7b1e121fe8a3f0a2c1
    units: m
  farms-mouse/meshes/stl/Tail18.stl:
    sha256: 17a083f8b6546407bc93bd00cf6d4d6adc35b1201d74dfd7ee5535c42ac1e0f2
    units: m
  farms-mouse/meshes/stl/Tail19.stl:
    sha256: 0673c99932bea57d1cbabc72deb942182eacd5aa03d618417df79240f5b7b2d1
    units: m
  farms-mouse/meshes/stl/Tail2.stl:
    sha256: cc63feb4352f19b3e372d7c246a7fbec59eb95fed66d784746624787c7dafcd8
    units: m
  farms-mouse/meshes/stl/Tail20.stl:
    sha256: 23c1ce04ce68cdf7a00f503db3ebeac2bf41b044a2587d8e80c898506375bc9b
    units: m
  farms-mouse/meshes/stl/Tail21.stl:
    sha256: 2721e751a80e01c9f2bf14f01bba016e3ee23e36f5e2af485b5e97ec6e121558
    units: m
  farms-mouse/meshes/stl/Tail22.stl:
    sha256: 5f0b2ade8855f3167e706258e655bb37761ed1de3ce4cdf6cd4df48bf72f6002
    units: m
  farms-mouse/meshes/stl/Tail23.stl:
    sha256: e58c45942356b81e47a2ab2a94d8f37074a8fb227d89a587386f490424bf55f3
    units: m
  farms-mouse/meshes/stl/Tail3.stl:
    sha256: 83a7699243d1ac1dea6887633107251879c3089536140176b8cf5d45f37366f9
    units: m
  farms-mouse/meshes/stl/Tail4.stl:
    sha256: 8ffba1619e3dd537a824b0dd7a29b3b98587163300658382fdbb851b39517a0c
    units: m
  farms-mouse/meshes/stl/Tail5.stl:
    sha256: ee461953920bf37e0b0163bb0a54e7f11892736eecfc9e11f9a9d18e837f2103
    units: m
  farms-mouse/meshes/stl/Tail6.stl:
    sha256: 8313ac6b3efbd5178c06ee25798b2c38fed3ac277a9e02212df652979d62a758
    units: m
  farms-mouse/meshes/stl/Tail7.stl:
    sha256: 14fd4e59223de1552a0610dd8646acbcb3d6feff142fcb0cf68dd71fb0b1358a
    units: m
  farms-mouse/meshes/stl/Tail8.stl:
    sha256: 60a61992579b1cc99a2c4c746c421717a57c52cc2c2fee7d42a2ba596ac9d9de
    units: m
  farms-mouse/meshes/stl/Tail9.stl:
    sha256: 7cb75bf5d7a55024f66ddf1f91ea1eb5a365713e30bac1f68534ee4a49c3f0b4
    units: m
  farms-mouse/meshes/stl/Thoracic1.stl:
    sha256: 6c765e8c60179c72e00db43bb4da6617fe7fab0a35ce3bde9be2d626286b8533
    units: m
  farms-mouse/meshes/stl/Thoracic10.stl:
    sha256: c560162e06cd066d19f2bdf8cb44bd8ffd6b845c544b1e48c064a22b9f2fc23d
    units: m
  farms-mouse/meshes/stl/Thoracic11.stl:
    sha256: 8c626b0c7f4169c34b147bd3c340ffec20a6e00d8082999160cee1d9c1761852
    units: m
  farms-mouse/meshes/stl/Thoracic12.stl:
    sha256: 3705e7bfafa8be9415fb2cdb995d0fb0097f3f737ad1973462fdd355dbb50657
    units: m
  farms-mouse/meshes/stl/Thoracic13.stl:
    sha256: bb3a36b9003735b861f6adbefe5147f1a003584e3e21ea4a3748df13cb5de93d
    units: m
  farms-mouse/meshes/stl/Thoracic2.stl:
    sha256: 86820a74ecce780c0d5d4a47a18dd6745fc68a4cbfbaa9e544861e6aceedd1ce
    units: m
  farms-mouse/meshes/stl/Thoracic3.stl:
    sha256: ee700676f4ac4091dd148906e163508bf37f6267c2417be892e429d187d714ff
    units: m
  farms-mouse/meshes/stl/Thoracic4.stl:
    sha256: f871370b971c16bfcf884427d20e787d0623ab8fa94eaf5dda14bc8eaa101409
    units: m
  farms-mouse/meshes/stl/Thoracic5.stl:
    sha256: d818fd4fcf1e827aaad62fabf8e6066add252894b1dc6a15484e3566edbf082c
    units: m
  farms-mouse/meshes/stl/Thoracic6.stl:
    sha256: c508e398de562304ff6b931b47c91289637d4a3a42c88d500874b9d0b40a3a42
    units: m
  farms-mouse/meshes/stl/Thoracic7.stl:
    sha256: 72ffcccc6d605a55f4c3b2da12b1b82a0f8a4e07f2101f1d388bf75a1c7ac644
    units: m
  farms-mouse/meshes/stl/Thoracic8.stl:
    sha256: 2a5b34b6765ae5540de25291c0afac7de5dabbac490698d53afd541168154aad
    units: m
  farms-mouse/meshes/stl/Thoracic9.stl:
    sha256: f992f04acf063c6b8f1a3fe85ad3c8b2074efec19f7579562e2bf3e16f0b5509
    units: m
  farms-mouse/muscles/names_by_dof.yaml:
    sha256: 63beb16164fd3b516f7ccf8ef41a12f8aacc9a5b37c00d79c1f280ee915a9279
  farms-mouse/muscles/right_forelimb.yaml:
    sha256: c0363695e8c7e0005aaaa102c6ad71e82b82b438bd3db15bb79f42306c267ccb
  farms-mouse/sdf/default_pose.yaml:
    sha256: 955b057b3b82c5f71ebad1200a2fb3ee599a95c6bc81e2a5239735dfe6a18000
  farms-mouse/sdf/mouse.sdf:
    sha256: 2fa3eba207275dfdbc0b2d9431298317e8117e528604d7f3f5c4588eeeac333d
  mocap/mouse_mocap_frames_0000-1799.h5:
    sha256: f0bd826ae7972f84fd47d45ec0fc57a7e7a9845ea915861815de881956d6415e
    units: mm
