asr_cache: /work/main/benchmarks/results/table1-row-wordset-1m/shared/asr-wordset.json
ngram_min: 1
ngram_max: 4
nlu_c: 10.0
nlu_clean_text: true
train_on_predicted: true
